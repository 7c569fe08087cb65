"""Synthetic views for tests and benchmarks: sharp-edged random textures, the view after a
camera rotation (a homography), a two-plane scene seen after rotation + translation (real
parallax), and random 3-D points seen by two cameras.

Frames: robot x forward, y left, z up; OpenCV camera x right, y down, z forward. A second
camera "at (yaw, centre)" is the first one turned counter-clockwise by yaw and moved to
`centre`, given in the first robot frame (metres).
"""

from __future__ import annotations

import cv2
import numpy as np

from services.perception.estimated.features import Intrinsics, camera_matrix
from services.perception.estimated.yaw import camera_rotation

# Rows: camera axes (x right, y down, z forward) written in robot axes (x fwd, y left, z up).
ROBOT_TO_CAMERA = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def default_intrinsics(width: int = 320, height: int = 240, hfov_deg: float = 120.0) -> Intrinsics:
    """Pinhole intrinsics of the simulator camera: square pixels, principal point at the
    centre of the pixel grid."""
    f = (width / 2) / np.tan(np.radians(hfov_deg) / 2)
    return (float(f), float(f), (width - 1) / 2, (height - 1) / 2)


def make_texture(
    shape: tuple[int, int], rng: np.random.Generator, density: float = 6e-3
) -> np.ndarray:
    """(H, W) uint8 texture of random filled rectangles and ellipses with sharp edges.

    Corners and blobs at many scales give SIFT something to find everywhere; a light blur
    removes the single-pixel aliasing that no real camera produces.
    """
    h, w = shape
    img = np.full((h, w), 128, np.uint8)
    for _ in range(int(density * h * w)):
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        a, b = (int(v) for v in rng.integers(3, 25, size=2))
        grey = int(rng.integers(0, 256))
        if rng.random() < 0.5:
            cv2.rectangle(img, (x - a, y - b), (x + a, y + b), grey, -1)
        else:
            angle = float(rng.uniform(0, 180))
            cv2.ellipse(img, (x, y), (a, b), angle, 0, 360, grey, -1, cv2.LINE_AA)
    return cv2.GaussianBlur(img, (0, 0), 0.7)


def rotate_view(image: np.ndarray, yaw: float, intrinsics: Intrinsics) -> np.ndarray:
    """The image a camera turned by `yaw` (rad, counter-clockwise) about its centre sees:
    warp by the infinite homography H = K R K^-1. Same shape, black outside the first view."""
    k = camera_matrix(intrinsics)
    h = k @ camera_rotation(yaw) @ np.linalg.inv(k)
    return cv2.warpPerspective(image, h, (image.shape[1], image.shape[0]))


def two_plane_view(
    image: np.ndarray,
    yaw: float,
    centre: tuple[float, float, float],
    intrinsics: Intrinsics,
    depths: tuple[float, float] = (3.0, 6.0),
) -> np.ndarray:
    """Second view of a scene made of two fronto-parallel planes: the left half of `image`
    (u < cx) painted on a plane at depth depths[0], the right half at depths[1] (metres, in
    the first camera). Ray-cast per pixel of the second camera, nearer plane first; rays
    through the step between the planes take the far plane. Black where nothing is seen."""
    h, w = image.shape[:2]
    k = camera_matrix(intrinsics)
    fx, fy, cx, cy = intrinsics
    r = camera_rotation(yaw)
    c = ROBOT_TO_CAMERA @ np.asarray(centre, np.float64)  # (3,) centre in camera-1 coords
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    pix = np.stack([u, v, np.ones_like(u)], axis=-1)  # (H, W, 3)
    rays = pix @ np.linalg.inv(k).T @ r  # (H, W, 3) ray directions in camera-1 coords (R^T d)
    sides = [(depths[0], lambda uu: uu < cx), (depths[1], lambda uu: uu >= cx)]
    sides.sort(key=lambda s: s[0])
    map_u = np.full((h, w), -1.0)
    map_v = np.full((h, w), -1.0)
    todo = np.ones((h, w), bool)
    for i, (z, on_plane) in enumerate(sides):
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = (z - c[2]) / rays[..., 2]
        p = c + lam[..., None] * rays  # (H, W, 3) hit point on the plane z = depth
        pu = fx * p[..., 0] / z + cx
        pv = fy * p[..., 1] / z + cy
        hit = todo & (lam > 0)
        if i == 0:
            hit &= on_plane(pu)
        map_u[hit], map_v[hit] = pu[hit], pv[hit]
        todo &= ~hit
    return cv2.remap(image, map_u.astype(np.float32), map_v.astype(np.float32), cv2.INTER_LINEAR)


def two_view_points(
    rng: np.random.Generator,
    n: int,
    yaw: float,
    centre: tuple[float, float, float],
    intrinsics: Intrinsics,
    noise_px: float = 0.3,
    depth_range: tuple[float, float] = (2.0, 10.0),
    size: tuple[int, int] = (320, 240),
) -> tuple[np.ndarray, np.ndarray]:
    """Random 3-D points in front of camera 1 projected into camera 1 and camera 2 (yaw,
    centre): (M, 2) pixels in each, M <= n, only points inside both images, with Gaussian
    pixel noise."""
    k = camera_matrix(intrinsics)
    w, h = size
    uv = rng.uniform([0, 0], [w, h], size=(n, 2))
    z = rng.uniform(*depth_range, size=n)
    x1 = (np.c_[uv, np.ones(n)] @ np.linalg.inv(k).T) * z[:, None]  # (n, 3) camera-1 coords
    c = ROBOT_TO_CAMERA @ np.asarray(centre, np.float64)
    x2 = (x1 - c) @ camera_rotation(yaw).T  # (n, 3) camera-2 coords
    front = x2[:, 2] > 0.1
    p2 = (x2 @ k.T)[:, :2] / x2[:, 2:3]
    inside = front & (p2[:, 0] >= 0) & (p2[:, 0] < w) & (p2[:, 1] >= 0) & (p2[:, 1] < h)
    p1 = uv[inside] + rng.normal(0, noise_px, size=(int(inside.sum()), 2))
    p2 = p2[inside] + rng.normal(0, noise_px, size=(int(inside.sum()), 2))
    return p1, p2
