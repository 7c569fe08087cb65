"""Baseline controller methods beside IntentReact: RoboHop and TANGO. Each
maps one Guidance (and, for TANGO, the camera frame) to the 10 robot-frame waypoints the
safety service executes, so every method runs through the same pipeline."""

from __future__ import annotations

import numpy as np

from shared.conventions import N_WAYPOINTS, WAYPOINT_SPACING


def ray_waypoints(angle: float, turn_in_place: bool = False) -> np.ndarray:
    """(10, 4) waypoints on a straight ray at `angle` (robot frame). For a turn in place the
    ray points sideways from the robot (x = 0) so the control law gives v = 0, |w| = max."""
    if turn_in_place:
        angle = float(np.sign(angle) or 1.0) * np.pi / 2
    r = WAYPOINT_SPACING * np.arange(1, N_WAYPOINTS + 1)
    c, s = np.cos(angle), np.sin(angle)
    x = np.zeros_like(r) if turn_in_place else r * c
    wp = np.stack([x, r * s, np.full_like(r, c), np.full_like(r, s)], axis=1)
    return wp.astype(np.float32)


def path_waypoints(path_xy: np.ndarray) -> np.ndarray:
    """(10, 4) waypoints resampled every 0.2 m along a robot-frame polyline starting near the
    robot; headings are the path tangent. Short paths repeat their end point."""
    pts = np.vstack([[0.0, 0.0], np.asarray(path_xy, np.float64)])
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    want = np.minimum(WAYPOINT_SPACING * np.arange(1, N_WAYPOINTS + 1), s[-1])
    x = np.interp(want, s, pts[:, 0])
    y = np.interp(want, s, pts[:, 1])
    dx = np.gradient(np.concatenate([[0.0], x]))[1:]
    dy = np.gradient(np.concatenate([[0.0], y]))[1:]
    n = np.hypot(dx, dy)
    n[n == 0] = 1.0
    return np.stack([x, y, dx / n, dy / n], axis=1).astype(np.float32)
