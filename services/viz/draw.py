"""Pixels for the image channels, numpy and OpenCV only: the object costmap coloured by
normalised topological distance, the BEV state grid with its waypoints, and the BEV as RGBA
cells for a Foxglove Grid. No Foxglove types here."""

from __future__ import annotations

import cv2
import numpy as np

from shared.bev import FREE, INFLATED, OBSTACLE, UNKNOWN
from shared.topoplan import OUTLIER_NORM, normalise_distances

# Inferno ramp as RGB, index 255 = brightest; near the goal is bright (as the step figure).
_INFERNO = cv2.applyColorMap(np.arange(256, dtype=np.uint8)[:, None], cv2.COLORMAP_INFERNO)[
    :, 0, ::-1
].copy()
OUTLIER_RGB = (90, 90, 90)  # unmatched or unreachable instances
NOTHING_RGB = (0, 0, 0)  # pixels of no listed instance

# RGBA per BEV state code; unknown cells are transparent in the 3D view.
BEV_RGBA = np.zeros((4, 4), np.uint8)
BEV_RGBA[UNKNOWN] = (40, 40, 40, 0)
BEV_RGBA[FREE] = (200, 200, 200, 110)
BEV_RGBA[INFLATED] = (230, 160, 60, 170)
BEV_RGBA[OBSTACLE] = (210, 40, 40, 230)
WAYPOINT_RGB = (255, 200, 0)
RAW_RGB = (255, 60, 60)
REFINED_RGB = (60, 255, 60)
ROBOT_RGB = (0, 255, 255)


def normalise(distances: list[float], outlier: float) -> tuple[np.ndarray, np.ndarray]:
    """(normalised in [0, 1], valid) per instance, the controller's own normalisation
    (shared.topoplan.normalise_distances): the nearest is 0, all are 0 when equal."""
    norm = normalise_distances(np.asarray(distances, np.float64), outlier)
    valid = norm != OUTLIER_NORM
    return np.where(valid, norm, 0.0), valid


def instance_colours(distances: list[float], outlier: float) -> np.ndarray:
    """(K, 3) uint8 RGB per instance: inferno by closeness to the goal, outliers grey."""
    norm, valid = normalise(distances, outlier)
    idx = np.rint(255.0 * (1.0 - norm)).astype(np.intp)
    colours = _INFERNO[idx]
    colours[~valid] = OUTLIER_RGB
    return colours


def paint_instances(instances: np.ndarray, ids: list[int], colours: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8: each pixel the colour of its instance id, black where not listed.
    One sorted lookup instead of a mask per instance."""
    out = np.zeros((*instances.shape, 3), np.uint8)
    if not len(ids):
        return out
    ids_arr = np.asarray(ids, np.int64)
    order = np.argsort(ids_arr, kind="stable")
    sorted_ids = ids_arr[order]
    pos = np.clip(np.searchsorted(sorted_ids, instances), 0, sorted_ids.size - 1)
    hit = sorted_ids[pos] == instances
    out[hit] = np.asarray(colours, np.uint8)[order][pos[hit]]
    return out


def costmap_rgb(
    instances: np.ndarray, ids: list[int], distances: list[float], outlier: float, scale: int
) -> np.ndarray:
    img = paint_instances(instances, ids, instance_colours(distances, outlier))
    return upscale(img, scale)


def upscale(img: np.ndarray, scale: int) -> np.ndarray:
    if scale == 1:
        return img
    return cv2.resize(
        img, (img.shape[1] * scale, img.shape[0] * scale), interpolation=cv2.INTER_NEAREST
    )


class BevGeometry:
    """Robot-frame extent of the BEV message grid (row 0 farthest forward, column 0 farthest
    left, as shared.bev); the cell size follows from the row count, since the safety service
    may downsample."""

    def __init__(self, forward: float, behind: float, lateral: float) -> None:
        self.forward, self.behind, self.lateral = forward, behind, lateral

    def cell(self, rows: int) -> float:
        return (self.forward + self.behind) / rows

    def pixel(self, x: float, y: float, rows: int, scale: int) -> tuple[int, int]:
        """(u, v) image pixel of robot-frame point (x, y) in the BEV image."""
        c = self.cell(rows) / scale
        return int((self.lateral - y) / c), int((self.forward - x) / c)


def bev_rgb(
    state: np.ndarray,
    geometry: BevGeometry,
    scale: int,
    waypoints: np.ndarray | None,
    raw: tuple[float, float] | None,
    refined: tuple[float, float] | None,
) -> np.ndarray:
    """The BEV state grid as an RGB image with predicted waypoints (dots), the raw waypoint
    (red ring), the refined one (green ring) and the robot (cyan)."""
    img = upscale(np.ascontiguousarray(BEV_RGBA[np.clip(state, 0, 3), :3]), scale)
    rows = state.shape[0]
    if waypoints is not None:
        for x, y in waypoints[:, :2]:
            cv2.circle(img, geometry.pixel(float(x), float(y), rows, scale), 2, WAYPOINT_RGB, -1)
    if raw is not None:
        cv2.circle(img, geometry.pixel(*raw, rows, scale), 5, RAW_RGB, 1)
    if refined is not None:
        cv2.circle(img, geometry.pixel(*refined, rows, scale), 5, REFINED_RGB, 2)
    cv2.circle(img, geometry.pixel(0.0, 0.0, rows, scale), 4, ROBOT_RGB, -1)
    return img


def bev_grid_rgba(state: np.ndarray) -> np.ndarray:
    """(cols, rows, 4) RGBA cells laid out for a Foxglove Grid in the robot frame: grid
    column j runs along +x (forward) and grid row i along +y (left), so the message grid is
    flipped on both axes and transposed."""
    rgba = BEV_RGBA[np.clip(state, 0, 3)]
    return np.ascontiguousarray(rgba[::-1, ::-1].transpose(1, 0, 2))


def encode(img: np.ndarray, fmt: str, jpeg_quality: int = 80) -> bytes:
    """RGB image -> JPEG or PNG bytes (PNG at the fastest compression level: the costmap and
    BEV are flat colour, so they stay small anyway)."""
    bgr = np.ascontiguousarray(img[..., ::-1])
    if fmt == "jpeg":
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
    else:
        ok, buf = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise ValueError(f"cannot encode a {img.shape} image as {fmt}")
    return buf.tobytes()
