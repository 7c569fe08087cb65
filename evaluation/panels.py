"""The four panels of the paper's step figure for one control step, drawn with OpenCV so a
whole run renders in seconds: camera, instance costmap, BEV with raw/refined waypoints,
intent arrow."""

from __future__ import annotations

import math

import cv2
import numpy as np

from services.safety.config import SafetyConfig
from shared.messages import CameraFrame, Guidance, VelocityCommand, Waypoints
from shared.topoplan import OUTLIER_NORM, normalise_distances

PANEL = (240, 320)  # rows, cols of each panel


def _label(img: np.ndarray, text: str) -> np.ndarray:
    cv2.putText(img, text, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def camera_panel(frame: CameraFrame | None) -> np.ndarray:
    if frame is None or frame.rgb is None:
        return _label(np.zeros((*PANEL, 3), np.uint8), "camera: -")
    return _label(cv2.resize(np.ascontiguousarray(frame.rgb), PANEL[::-1]), "camera")


def costmap_panel(g: Guidance | None) -> np.ndarray:
    """Instances coloured by normalised topological distance (near goal = bright), outliers grey."""
    img = np.zeros((*g.instances.shape, 3), np.uint8) if g is not None else None
    if g is None:
        return _label(np.zeros((*PANEL, 3), np.uint8), "costmap: -")
    norm = normalise_distances(np.asarray(g.distances), g.outlier)
    for inst_id, n in zip(g.instance_ids, norm, strict=True):
        m = g.instances == inst_id
        if n >= OUTLIER_NORM:
            img[m] = (90, 90, 90)
        else:
            c = cv2.applyColorMap(np.array([[int(255 * (1 - n))]], np.uint8), cv2.COLORMAP_INFERNO)
            img[m] = c[0, 0, ::-1]
    big = cv2.resize(img, PANEL[::-1], interpolation=cv2.INTER_NEAREST)
    return _label(big, f"costmap ({g.subgoal_from})")


def bev_panel(
    cmd: VelocityCommand | None, wp: Waypoints | None, safety: SafetyConfig = SafetyConfig()
) -> np.ndarray:
    if cmd is None or cmd.bev is None:
        return _label(np.zeros((*PANEL, 3), np.uint8), "BEV: -")
    colours = np.array([[40, 40, 40], [200, 200, 200], [120, 120, 200], [30, 30, 200]], np.uint8)
    img = colours[np.clip(cmd.bev, 0, 3)]
    rows, cols = cmd.bev.shape
    cell = (safety.forward + safety.behind) / rows
    scale = min(PANEL[0] / rows, PANEL[1] / cols)
    big = cv2.resize(img, (int(cols * scale), int(rows * scale)), interpolation=cv2.INTER_NEAREST)
    out = np.zeros((*PANEL, 3), np.uint8)
    out[: big.shape[0], : big.shape[1]] = big

    def px(x: float, y: float) -> tuple[int, int]:
        return (int((safety.lateral - y) / cell * scale), int((safety.forward - x) / cell * scale))

    if wp is not None:
        for x, y in wp.waypoints[:, :2]:
            cv2.circle(out, px(float(x), float(y)), 2, (0, 200, 255), -1)
    cv2.circle(out, px(*cmd.raw_waypoint), 5, (0, 0, 255), 1)
    cv2.circle(out, px(*cmd.refined_waypoint), 5, (0, 255, 0), 2)
    cv2.circle(out, px(0.0, 0.0), 4, (255, 255, 0), -1)
    tag = "stop: " + cmd.reason if cmd.stopped else cmd.reason
    return _label(out, f"BEV v={cmd.v:.2f} w={cmd.w:+.2f} {tag}")


def intent_panel(wp: Waypoints | None) -> np.ndarray:
    out = np.zeros((*PANEL, 3), np.uint8)
    c = (PANEL[1] // 2, PANEL[0] // 2 + 20)
    cv2.circle(out, c, 80, (80, 80, 80), 1)
    cv2.arrowedLine(out, c, (c[0], c[1] - 80), (120, 120, 120), 1, tipLength=0.1)  # heading
    if wp is None:
        return _label(out, "intent: -")
    phi = math.atan2(wp.intent[1], wp.intent[0])
    tip = (int(c[0] - 80 * math.sin(phi)), int(c[1] - 80 * math.cos(phi)))  # robot x up, y left
    cv2.arrowedLine(out, c, tip, (0, 255, 0), 3, tipLength=0.15)
    src = wp.intent_source + (" (fallback)" if wp.fallback else "")
    return _label(out, f"intent {math.degrees(phi):+.0f} deg [{src}]")


def step_figure(frame, guidance, waypoints, cmd) -> np.ndarray:
    """(480, 640, 3) RGB: camera | costmap over BEV | intent."""
    top = np.hstack([camera_panel(frame), costmap_panel(guidance)])
    bottom = np.hstack([bev_panel(cmd, waypoints), intent_panel(waypoints)])
    return np.vstack([top, bottom])
