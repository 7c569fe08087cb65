"""Last check before a command is sent: the arc that (v, w) drives over the next
`horizon_s` must be free on the BEV. The refined waypoint may point sideways while the robot
still faces the obstacle (w turns it only gradually), so speed is capped by the path the
base will really follow, not by the straight segment to the waypoint."""

from __future__ import annotations

import numpy as np

from services.safety.refine import free_prefix
from shared.bev import Bev

SCALES = np.array([1.0, 0.8, 0.6, 0.4, 0.25, 0.1])


def limit_speed(bev: Bev, v: float, w: float, horizon_s: float) -> float:
    """Largest v' <= v (from a few fractions of v, or 0) whose arc at the same turn rate is
    free for v' * horizon_s metres."""
    if v <= 0.0:
        return 0.0
    vs = v * SCALES
    length = vs * horizon_s
    n = max(2, int(np.ceil(length[0] / (bev.spec.cell / 2))) + 1)
    x, y, s = arc_points(vs, w, length, n)
    free = free_prefix(bev, x, y, s)
    ok = free >= length - 1e-9
    return float(vs[np.argmax(ok)]) if ok.any() else 0.0


def arc_points(
    vs: np.ndarray, w: float, length: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, n) x, y and path length along unicycle arcs (curvature w / v) of each speed."""
    s = length[:, None] * np.linspace(0.0, 1.0, n)[None, :]
    kappa = (w / vs)[:, None]
    straight = np.abs(kappa) < 1e-6
    safe_k = np.where(straight, 1.0, kappa)
    x = np.where(straight, s, np.sin(safe_k * s) / safe_k)
    y = np.where(straight, 0.0, (1.0 - np.cos(safe_k * s)) / safe_k)
    return x, y, s
