"""Class-agnostic instance segmentation from RGB + depth: the estimated mode's stand-in for
FastSAM, a small U-Net trained on the simulator's own masks (training/segmentation.py).

The network predicts two maps, foreground (any object, wall segment or door part; not floor or
ceiling) and instance boundary, at the camera's resolution: a U-Net at half resolution plus a
full-resolution refinement stage (thin door-frame sides and far wall segments are a few pixels
wide). Instances = connected components of foreground minus boundary,
grown back over the foreground. Inference runs the exported ONNX file with OpenCV's dnn module,
so a perception host needs no torch. `preprocess` is the one input encoding of training and
inference.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

Intrinsics = tuple[float, float, float, float]  # (fx, fy, cx, cy) in pixels

INPUT_SHAPE = (240, 320)  # rows x cols of the network input: the camera's resolution
TRUNK_SHAPE = (120, 160)  # the U-Net's own resolution: half the input's
IN_CHANNELS = 5  # R, G, B, depth, height above the floor
# RGB as (x / 255 - mean) / std; the simulator's textures have about this spread
RGB_MEAN, RGB_STD = 0.5, 0.25
DEPTH_MAX = 8.0  # metres: rooms and corridors are imaged within this; beyond it is clipped
HEIGHT_RANGE = (-0.2, 2.8)  # metres above the floor: below the floor to above a 2.5 m ceiling


def _check_frame(
    rgb: np.ndarray, depth: np.ndarray, camera_height: float, intrinsics: Intrinsics
) -> None:
    if not isinstance(rgb, np.ndarray) or rgb.dtype != np.uint8 or rgb.ndim != 3:
        raise ValueError(
            f"rgb must be a uint8 (H, W, 3) array, got {type(rgb).__name__} "
            f"{getattr(rgb, 'dtype', None)} {getattr(rgb, 'shape', None)}"
        )
    if rgb.shape[2] != 3:
        raise ValueError(f"rgb must have 3 channels (H, W, 3), got shape {rgb.shape}")
    if not isinstance(depth, np.ndarray) or depth.dtype != np.float32:
        raise ValueError(
            f"depth must be a float32 (H, W) array of metres, got {type(depth).__name__} "
            f"{getattr(depth, 'dtype', None)}"
        )
    if depth.shape != rgb.shape[:2]:
        raise ValueError(f"depth shape {depth.shape} must equal rgb's (H, W) {rgb.shape[:2]}")
    if not np.isfinite(camera_height) or camera_height <= 0:
        raise ValueError(f"camera_height must be > 0 metres, got {camera_height!r}")
    if len(intrinsics) != 4 or intrinsics[0] <= 0 or intrinsics[1] <= 0:
        raise ValueError(f"intrinsics must be (fx, fy, cx, cy) with fx, fy > 0, got {intrinsics!r}")


def height_above_floor(
    depth: np.ndarray, camera_height: float, intrinsics: Intrinsics
) -> np.ndarray:
    """(H, W) float32 metres above the floor of every pixel: up = h - (v - cy) * d / fy."""
    _, fy, _, cy = intrinsics
    v = np.arange(depth.shape[0], dtype=np.float32)[:, None]  # (H, 1)
    return (camera_height - (v - cy) * depth / fy).astype(np.float32)


def subsample(image: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Nearest-neighbour resampling of the first two axes to `shape` (rows, cols); used for
    depth, height, labels and the way back from network to camera resolution. An image
    already of that shape is returned as it is (no copy)."""
    if image.shape[:2] == tuple(shape):
        return image
    rows = np.arange(shape[0]) * image.shape[0] // shape[0]
    cols = np.arange(shape[1]) * image.shape[1] // shape[1]
    return image[np.ix_(rows, cols)]


def preprocess(
    rgb: np.ndarray, depth: np.ndarray, camera_height: float, intrinsics: Intrinsics
) -> np.ndarray:
    """One frame -> the network input (5, 240, 320) float32: normalised RGB, depth clipped to
    [0, DEPTH_MAX] and scaled to [0, 1], height above the floor scaled to [0, 1].

    A frame of another size is resampled: depth and height by nearest neighbour (a mean across
    a depth edge is a point in the air), RGB by area. Raises ValueError naming the bad input."""
    _check_frame(rgb, depth, camera_height, intrinsics)
    h, w = INPUT_SHAPE
    up = subsample(height_above_floor(depth, camera_height, intrinsics), INPUT_SHAPE)  # (h, w)
    d = subsample(depth, INPUT_SHAPE)  # (h, w)
    if rgb.shape[:2] != INPUT_SHAPE:
        rgb = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
    colour = rgb.astype(np.float32)
    colour = (colour / 255.0 - RGB_MEAN) / RGB_STD  # (h, w, 3)
    lo, hi = HEIGHT_RANGE
    x = np.empty((IN_CHANNELS, h, w), np.float32)
    x[:3] = colour.transpose(2, 0, 1)
    x[3] = np.clip(np.nan_to_num(d, nan=DEPTH_MAX, posinf=DEPTH_MAX), 0.0, DEPTH_MAX) / DEPTH_MAX
    x[4] = (np.clip(np.nan_to_num(up, nan=lo), lo, hi) - lo) / (hi - lo)
    return x


@dataclass(frozen=True)
class PostProcess:
    """Logits -> instances. Thresholds are on probabilities; sizes in pixels of the maps."""

    fg_threshold: float = 0.5
    # chosen with the shipped model on validation scenes 900-909 (bench/segmentation.py
    # --boundary ... --min-seed ...): the highest recall@0.5 that keeps precision@0.5 >= 0.65
    # at both camera heights. A low boundary threshold splits touching objects the network's
    # soft boundaries would merge; a 9 px seed (full resolution) drops the fragments it makes
    boundary_threshold: float = 0.1
    min_seed_pixels: int = 9
    # growth steps of one pixel: the boundary band is 1-3 px wide, so seeds meet long before
    max_grow_steps: int = 16

    def __post_init__(self) -> None:
        for name in ("fg_threshold", "boundary_threshold"):
            v = getattr(self, name)
            if not 0.0 < v < 1.0:
                raise ValueError(f"PostProcess.{name}={v!r} must lie in (0, 1)")
        if self.min_seed_pixels < 1 or self.max_grow_steps < 0:
            raise ValueError(
                f"PostProcess min_seed_pixels={self.min_seed_pixels!r} must be >= 1 and "
                f"max_grow_steps={self.max_grow_steps!r} >= 0"
            )


def _logit(p: float) -> float:
    return float(np.log(p / (1.0 - p)))


def instances_from_maps(
    fg_logit: np.ndarray,
    boundary_logit: np.ndarray,
    out_shape: tuple[int, int] | None = None,
    params: PostProcess = PostProcess(),
) -> np.ndarray:
    """(h, w) foreground and boundary logits -> int32 label image (0 = none) at `out_shape`.

    Seeds are the 4-connected components of foreground minus boundary with at least
    `min_seed_pixels`; each grows one pixel per step into unlabelled foreground (a geodesic
    nearest-seed assignment: growth never leaves the foreground, so it cannot jump a gap);
    foreground no seed reaches stays 0. Labels are upsampled by nearest neighbour."""
    if fg_logit.ndim != 2 or fg_logit.shape != boundary_logit.shape:
        raise ValueError(
            f"fg_logit and boundary_logit must be same-shape (h, w) maps, got "
            f"{fg_logit.shape} and {boundary_logit.shape}"
        )
    fg = fg_logit > _logit(params.fg_threshold)  # (h, w) bool
    seeds = fg & ~(boundary_logit > _logit(params.boundary_threshold))
    n, comp, stats, _ = cv2.connectedComponentsWithStats(seeds.astype(np.uint8), connectivity=4)
    keep = stats[:, cv2.CC_STAT_AREA] >= params.min_seed_pixels
    keep[0] = False
    relabel = np.zeros(n, np.int32)
    relabel[keep] = np.arange(1, int(keep.sum()) + 1, dtype=np.int32)
    labels = relabel[comp]  # (h, w) int32, 1..K
    kernel = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    for _ in range(params.max_grow_steps):
        todo = fg & (labels == 0)
        if not todo.any():
            break
        # float32 holds ids exactly up to 2**24; max-dilation breaks ties towards the higher id
        grown = cv2.dilate(labels.astype(np.float32), kernel).astype(np.int32)
        fill = todo & (grown > 0)
        if not fill.any():
            break
        labels[fill] = grown[fill]
    return labels if out_shape is None else subsample(labels, out_shape)


class Segmenter:
    """The exported segmentation network (ONNX, run by OpenCV dnn) plus its post-processing."""

    def __init__(self, onnx_path: str | Path, params: PostProcess = PostProcess()) -> None:
        path = Path(onnx_path)
        if not path.is_file():
            raise FileNotFoundError(
                f"segmentation model {path} not found; train one with `intentreact train seg`"
            )
        self.net = cv2.dnn.readNetFromONNX(str(path))
        self.params = params

    def logits(self, x: np.ndarray) -> np.ndarray:
        """(5, 240, 320) float32 from preprocess() -> (2, h, w) float32 logits (channel 0
        foreground, 1 boundary) at the model's output resolution: the input's, or half of it
        for a model without the refinement stage."""
        if x.shape != (IN_CHANNELS, *INPUT_SHAPE) or x.dtype != np.float32:
            raise ValueError(
                f"network input must be float32 ({IN_CHANNELS}, {INPUT_SHAPE[0]}, "
                f"{INPUT_SHAPE[1]}) from preprocess(), got {x.dtype} {x.shape}"
            )
        self.net.setInput(np.ascontiguousarray(x[None]))
        return np.asarray(self.net.forward(), np.float32)[0]

    def __call__(
        self, rgb: np.ndarray, depth: np.ndarray, camera_height: float, intrinsics: Intrinsics
    ) -> np.ndarray:
        """One camera frame -> int32 (H, W) instance labels at the frame's resolution."""
        out = self.logits(preprocess(rgb, depth, camera_height, intrinsics))  # (2, h, w)
        return instances_from_maps(out[0], out[1], depth.shape, self.params)
