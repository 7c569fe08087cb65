"""Analytic z-depth of a flat floor plus axis-aligned boxes in the robot frame, for tests and
the benchmark where no simulator is wanted. Ray of pixel (u, v) per metre of z-depth:
(1, -(u - cx)/fx, -(v - cy)/fy), from the camera at (0, 0, camera_height)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Box:
    """Robot-frame box x0..x1, y0..y1, floor to `top` metres."""

    x0: float
    x1: float
    y0: float
    y1: float
    top: float = 1.0


def default_intrinsics(
    width: int = 320, height: int = 240, hfov_deg: float = 120.0
) -> tuple[float, float, float, float]:
    """Square pixels, principal point at the image centre (docs/architecture.md camera)."""
    f = (width / 2) / math.tan(math.radians(hfov_deg) / 2)
    return (f, f, (width - 1) / 2, (height - 1) / 2)


def render_depth(
    boxes: list[Box],
    width: int = 320,
    height: int = 240,
    intrinsics: tuple[float, float, float, float] | None = None,
    camera_height: float = 0.4,
    ceiling: float | None = 2.5,
) -> np.ndarray:
    """(height, width) float32 z-depth; rays that hit nothing within 100 m get inf."""
    fx, fy, cx, cy = intrinsics or default_intrinsics(width, height)
    a = (-(np.arange(width) - cx) / fx)[None, :]  # left per metre of depth
    b = (-(np.arange(height) - cy) / fy)[:, None]  # up per metre of depth
    a, b = np.broadcast_arrays(a, b)
    depth = np.full((height, width), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.where(b < 0, camera_height / -b, depth)  # floor z = 0
        if ceiling is not None:
            depth = np.minimum(depth, np.where(b > 0, (ceiling - camera_height) / b, np.inf))
        for box in boxes:
            # Slab intersection of the ray d -> (d, a d, h + b d) with the box, d >= 0.
            lo, hi = np.zeros_like(depth), np.full_like(depth, np.inf)
            for o, k, s0, s1 in (
                (0.0, np.ones_like(a), box.x0, box.x1),
                (0.0, a, box.y0, box.y1),
                (camera_height, b, 0.0, box.top),
            ):
                t0, t1 = (s0 - o) / k, (s1 - o) / k
                near, far = np.minimum(t0, t1), np.maximum(t0, t1)
                inside = (o >= s0) & (o <= s1)
                near = np.where(k == 0, np.where(inside, -np.inf, np.inf), near)
                far = np.where(k == 0, np.where(inside, np.inf, -np.inf), far)
                lo, hi = np.maximum(lo, near), np.minimum(hi, far)
            depth = np.where((lo <= hi) & (lo < depth), lo, depth)
    depth[depth > 100] = np.inf
    return depth.astype(np.float32)
