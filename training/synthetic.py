"""Small synthetic dataset with a known rule, for the CI-sized training run.

Each sample paints a few rectangles with random topological distances. The label drives
along an arc toward the nearest instance when the intent points ahead, and turns toward
the intent when it points behind, so both the costmap and the intent carry signal.
"""

from __future__ import annotations

import numpy as np

from shared.conventions import COSTMAP_SHAPE, N_WAYPOINTS, WAYPOINT_SPACING
from training.dataset import Samples, pack_sample

H, W = COSTMAP_SHAPE
HALF_FOV = np.deg2rad(60.0)
N_WP = N_WAYPOINTS


def arc_waypoints(final_heading: float) -> np.ndarray:
    """10 waypoints 0.2 m apart whose heading turns linearly to `final_heading`: (10, 4)."""
    headings = final_heading * np.arange(1, N_WP + 1) / N_WP
    xy = np.cumsum(
        WAYPOINT_SPACING * np.stack([np.cos(headings), np.sin(headings)], axis=1), axis=0
    )
    return np.concatenate([xy, np.cos(headings)[:, None], np.sin(headings)[:, None]], axis=1)


def make_synthetic(n: int, seed: int = 0, samples_per_scene: int = 16) -> Samples:
    rng = np.random.default_rng(seed)
    index = np.zeros((n, H, W), dtype=np.uint8)
    distances = np.full((n, 6), np.nan, dtype=np.float32)
    intent = np.zeros((n, 2), dtype=np.float32)
    waypoints = np.zeros((n, N_WP, 4), dtype=np.float32)
    for i in range(n):
        k = int(rng.integers(2, 7))
        inst = np.zeros((H, W), dtype=np.int32)
        cols = np.sort(rng.choice(np.arange(4, W - 4), size=k, replace=False))
        for j, c in enumerate(cols):  # one box per column anchor, later boxes paint over earlier
            half_w, r0, r1 = (
                int(rng.integers(2, 8)),
                int(rng.integers(5, 30)),
                int(rng.integers(35, 58)),
            )
            inst[r0:r1, max(0, c - half_w) : c + half_w] = 10 + j
        ids = [10 + j for j in range(k) if (inst == 10 + j).any()]
        dist = rng.uniform(1.0, 15.0, size=len(ids))
        idx, d = pack_sample(inst, ids, list(dist))
        index[i], distances[i, : d.size] = idx, d
        best_cols = np.nonzero((inst == ids[int(np.argmin(dist))]).any(axis=0))[0]
        bearing = -(best_cols.mean() - W / 2) / (W / 2) * HALF_FOV
        phi = rng.uniform(-np.pi, np.pi)
        intent[i] = (np.cos(phi), np.sin(phi))
        waypoints[i] = arc_waypoints(bearing if np.cos(phi) > 0 else 0.8 * phi)
    return Samples(
        index=index,
        distances=distances,
        outlier=np.full(n, 1e3, dtype=np.float32),
        intent=intent,
        intent_valid=np.ones(n, dtype=bool),
        remaining=rng.uniform(1.0, 20.0, size=n).astype(np.float32),
        waypoints=waypoints,
        scene_seed=(np.arange(n) // samples_per_scene).astype(np.int32),
        pose=np.zeros((n, 3)),
    )
