"""The geodesic expert: the next 10 waypoints, 0.2 m apart, along a state's own geodesic path
(the controllers' training labels, and the evaluation's `expert` bound).

The path descends the goal object's geodesic distance field on the expert's grid graph (the
shortest-path predecessor of every cell), is lightly smoothed so grid staircases do not show
in the headings, and is resampled by arc length. Output in the robot frame (x fwd, y left).
"""

from __future__ import annotations

import numpy as np

from services.sim.geodesic import Geodesic
from shared.conventions import N_WAYPOINTS, WAYPOINT_SPACING

SMOOTH_M = 0.3  # moving-average window along the path, metres
FINE = 0.05  # metres between resampled points before smoothing


def descend(
    geo: Geodesic, field_per_node: np.ndarray, xy: np.ndarray, max_length: float
) -> np.ndarray:
    """(M, 2) world path from xy down the distance field until the goal region or max_length."""
    g = geo.graph
    node = geo.node_of(xy)
    pts = [np.asarray(xy, np.float64)[:2], geo.xy_of([node])[0]]
    length = float(np.hypot(*(pts[1] - pts[0])))
    while field_per_node[node] > 0 and length < max_length:
        lo, hi = g.indptr[node], g.indptr[node + 1]
        nbr, w = g.indices[lo:hi], g.data[lo:hi]
        k = int(np.argmin(field_per_node[nbr] + w))
        if not field_per_node[nbr[k]] < field_per_node[node]:
            break  # unreachable or a plateau: no strictly closer cell
        node = int(nbr[k])
        length += float(w[k])
        pts.append(geo.xy_of([node])[0])
    return np.array(pts)


def resample(xy: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points every `step` metres along a polyline (first point kept) and their arc lengths."""
    seg = np.hypot(*np.diff(xy, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return xy[:1].copy(), np.zeros(1)
    at = np.append(np.arange(0.0, s[-1], step), s[-1])
    return np.stack([np.interp(at, s, xy[:, 0]), np.interp(at, s, xy[:, 1])], axis=1), at


def smooth(xy: np.ndarray, window: int) -> np.ndarray:
    """Moving average with the ends held (start stays exactly at the robot)."""
    if len(xy) < 3 or window < 2:
        return xy
    pad = window // 2
    padded = np.concatenate([np.repeat(xy[:1], pad, 0), xy, np.repeat(xy[-1:], pad, 0)])
    kernel = np.ones(window) / window
    out = np.stack([np.convolve(padded[:, i], kernel, mode="valid") for i in range(2)], axis=1)[
        : len(xy)
    ]
    out[0], out[-1] = xy[0], xy[-1]
    return out


def waypoint_labels(path_xy: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(10, 4) x, y, cos, sin in the robot frame at `pose`; short paths repeat their end."""
    fine, _ = resample(path_xy, FINE)
    fine = smooth(fine, max(1, int(round(SMOOTH_M / FINE))) | 1)
    seg = np.hypot(*np.diff(fine, axis=0).T) if len(fine) > 1 else np.zeros(0)
    arc = np.concatenate([[0.0], np.cumsum(seg)])  # re-measured after smoothing
    total = arc[-1]
    at = np.minimum(WAYPOINT_SPACING * np.arange(1, N_WAYPOINTS + 1), total)
    x, y = np.interp(at, arc, fine[:, 0]), np.interp(at, arc, fine[:, 1])
    # heading = path tangent over +-FINE; at the path end use the last segment's direction
    a0, a1 = np.maximum(at - FINE, 0.0), np.minimum(at + FINE, total)
    dx = np.interp(a1, arc, fine[:, 0]) - np.interp(a0, arc, fine[:, 0])
    dy = np.interp(a1, arc, fine[:, 1]) - np.interp(a0, arc, fine[:, 1])
    if total <= 0:  # already at the goal: stand still, keep the current heading
        dx, dy = np.full(N_WAYPOINTS, np.cos(pose[2])), np.full(N_WAYPOINTS, np.sin(pose[2]))
    heading = np.arctan2(dy, dx) - pose[2]
    c, s_ = np.cos(pose[2]), np.sin(pose[2])
    rx, ry = x - pose[0], y - pose[1]
    return np.stack(
        [c * rx + s_ * ry, -s_ * rx + c * ry, np.cos(heading), np.sin(heading)], axis=1
    ).astype(np.float32)


def expert_labels(geo, field_nodes: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(10, 4) expert waypoints from `pose` down the goal's distance field (per graph node)."""
    path = descend(geo, field_nodes, pose[:2], max_length=N_WAYPOINTS * WAYPOINT_SPACING + 0.6)
    return waypoint_labels(path, pose)


def goal_field(geo, goal_object: int) -> np.ndarray:
    """The goal object's geodesic distance per graph node (what `descend` walks down)."""
    grid = geo.object_distance_field(goal_object)
    return grid[geo.cells[:, 0], geo.cells[:, 1]]
