"""A synthetic teach traversal: objects as camera-facing squares of constant depth, drawn
with the camera convention of docs/architecture.md. For tests and benchmarks of the map
builder without the simulator (same fields as services.sim.traversal.Traversal)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class SyntheticTraversal:
    rgb: np.ndarray
    depth: np.ndarray
    instances: np.ndarray
    poses: np.ndarray
    intrinsics: np.ndarray
    camera_height: float
    scene_seed: int
    objects: dict[int, np.ndarray]  # instance id -> world point (x, y, z) of its centre


def intrinsics_for(width: int, height: int, hfov_deg: float = 120.0) -> np.ndarray:
    fx = (width / 2) / np.tan(np.radians(hfov_deg) / 2)
    return np.array([fx, fx, width / 2 - 0.5, height / 2 - 0.5])


def render(
    objects: dict[int, np.ndarray],
    pose: np.ndarray,
    intrinsics: np.ndarray,
    camera_height: float,
    shape: tuple[int, int] = (240, 320),
    radius: float = 0.25,
    background_depth: float = 8.0,
) -> tuple[np.ndarray, np.ndarray]:
    """(instances, depth) seen from `pose`: floor (id 1) below the horizon, wall (id 2) above,
    each object a square of half-size `radius` at its forward depth, far ones first."""
    h, w = shape
    fx, fy, cx, cy = intrinsics
    inst = np.full(shape, 2, np.int32)
    inst[int(cy) + 1 :] = 1
    depth = np.full(shape, background_depth, np.float32)
    c, s = np.cos(pose[2]), np.sin(pose[2])
    seen = []
    for oid, p in objects.items():
        dx, dy = p[0] - pose[0], p[1] - pose[1]
        fwd, left = c * dx + s * dy, -s * dx + c * dy
        if fwd > 0.3:
            seen.append((fwd, oid, cx - left * fx / fwd, cy - (p[2] - camera_height) * fy / fwd))
    for fwd, oid, u, v in sorted(seen, reverse=True):
        half = radius * fx / fwd
        u0, u1 = int(round(u - half)), int(round(u + half))
        v0, v1 = int(round(v - half)), int(round(v + half))
        u0, v0, u1, v1 = max(u0, 0), max(v0, 0), min(u1, w), min(v1, h)
        if u0 < u1 and v0 < v1:
            inst[v0:v1, u0:u1] = oid
            depth[v0:v1, u0:u1] = fwd
    return inst, depth


def corridor_traversal(
    steps: int = 12,
    objects_per_side: int = 8,
    shape: tuple[int, int] = (240, 320),
    camera_height: float = 1.3,
    seed: int = 0,
) -> SyntheticTraversal:
    """A straight teach run along +x past objects on both sides of a 2 m wide corridor."""
    rng = np.random.default_rng(seed)
    objects: dict[int, np.ndarray] = {}
    for k in range(2 * objects_per_side):
        side = 1.0 if k % 2 else -1.0
        x = 1.0 + (k // 2) * 1.2 + rng.uniform(-0.2, 0.2)
        objects[10 + k] = np.array([x, side * rng.uniform(0.8, 1.4), rng.uniform(0.3, 1.0)])
    xs = np.linspace(0.0, (objects_per_side - 1) * 1.2, steps)
    poses = np.stack([xs, np.zeros(steps), np.zeros(steps)], axis=1)
    return traversal_of(objects, poses, camera_height, shape, seed)


def traversal_of(
    objects: dict[int, np.ndarray],
    poses: np.ndarray,
    camera_height: float = 1.3,
    shape: tuple[int, int] = (240, 320),
    seed: int = 0,
) -> SyntheticTraversal:
    """The teach run of `objects` seen from each of `poses` (M, 3), colour left black."""
    intr = intrinsics_for(shape[1], shape[0])
    rendered = [render(objects, p, intr, camera_height, shape) for p in poses]
    inst = np.stack([r[0] for r in rendered])
    depth = np.stack([r[1] for r in rendered])
    rgb = np.zeros((*inst.shape, 3), np.uint8)
    return SyntheticTraversal(rgb, depth, inst, poses, intr, camera_height, seed, objects)
