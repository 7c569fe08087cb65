"""A way round what blocks the waypoint's direction: the shortest free path on the BEV grid
toward a point `reach` metres along that direction, and the point on it to steer at.

Beside a door jamb, or with the intent pointing through a wall, every straight direction
near the waypoint is blocked for `min_distance`, while the opening a little to the side is
free all the way through. A straight-line search around the waypoint cannot see that; a path
over the free cells can: it goes through the opening when that brings the robot nearer the
point the controller asked for. The point to steer at is chosen on the same cells, so it may
lie on unseen floor beside the robot; only the arc the base then drives is checked against the
grid as seen: at the slowed speed the arc check looks a few centimetres ahead, and a base
steered this way before the side search ("blocked"), before the spin escape existed, crept
along walls it only remembered in 9 of 972 evaluation episodes. Tried only where the robot
would otherwise turn on the spot ("stuck") it touched nothing in 1,200 validation episodes
and a wall in 1 of 972 evaluation episodes. With the spin escape and its floor memory,
"blocked" (the default on version-2 scenes) touched nothing in 1,380 validation episodes and
shortens the paths of successes further (README, "The free-path fallback")."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import dijkstra

from shared.bev import FREE, UNKNOWN, Bev
from shared.grid import chain_to, grid_graph


@dataclass(frozen=True)
class PathParams:
    reach: float = 3.0  # the target: this far along the waypoint's direction
    min_gain: float = 0.5  # the path must end at least this much nearer the target
    escape: float = 0.3  # margin (not contact) cells this near the robot count as free
    unseen: float = 1.0  # unseen cells this near the robot may be crossed
    detour_weight: float = 0.1  # cost of a metre of path, in metres nearer the target


@dataclass(frozen=True)
class LocalPath:
    path: np.ndarray  # (P, 2) robot-frame cell centres from the robot to the path's end
    along: np.ndarray  # (P,) path length to each of them
    gain: float  # how much nearer the target the path's end is than the robot
    passable: np.ndarray  # (rows, cols) bool: the cells the path may cross


def path_toward(bev: Bev, theta: float, params: PathParams | None = None) -> LocalPath | None:
    """The free path toward (reach, theta), or None when no free cell brings the robot
    `min_gain` nearer that target than it stands now."""
    p = params or PathParams()
    if not math.isfinite(theta):
        raise ValueError(f"theta={theta}: must be finite")
    sp = bev.spec
    cx, cy = sp.centers()
    # unseen cells near the robot may be crossed (the camera sees 60 deg to each side: the
    # floor beside a jamb is never in view); cells near a seen or remembered obstacle may not.
    # The path ends on floor seen free: what lies behind unseen cells is not known.
    r2 = cx * cx + cy * cy
    seen = bev.state == FREE
    free = seen | ((bev.state == UNKNOWN) & (r2 <= p.unseen * p.unseen))
    # a robot standing inside the safety margin may leave it, as along a straight segment
    free |= (r2 <= p.escape * p.escape) & ~bev.core
    sr, sc, _ = sp.to_cell(np.array([0.0]), np.array([0.0]))
    start = (int(sr[0]), int(sc[0]))
    free[start] = True  # the robot stands where it stands
    graph, node = grid_graph(free, sp.cell)
    bound = p.reach * (1.0 + p.detour_weight) + p.reach
    dist, pred = dijkstra(graph, indices=node[start], return_predecessors=True, limit=bound)
    tx, ty = p.reach * math.cos(theta), p.reach * math.sin(theta)
    fx, fy = cx[free], cy[free]  # node indices are the free cells in row-major order
    to_target = np.hypot(fx - tx, fy - ty)
    ends = np.isfinite(dist) & seen[free]
    cost = np.where(ends, to_target + p.detour_weight * dist, np.inf)
    best = int(np.argmin(cost))
    gain = p.reach - float(to_target[best])
    if not np.isfinite(cost[best]) or gain < p.min_gain:
        return None
    chain = chain_to(pred, best)
    path = np.stack([fx[chain], fy[chain]], axis=1)
    path[0] = (0.0, 0.0)
    return LocalPath(path, dist[chain], gain, free)


def steer_point(bev: Bev, found: LocalPath, lookahead: float) -> tuple[float, float]:
    """The farthest point of the path within `lookahead` of path length whose straight
    segment from the robot crosses only cells the path may cross (string pulling), unseen
    ones near the robot included: only the arc check then limits the speed."""
    path, along = found.path, found.along
    ahead = np.flatnonzero((along > 0.0) & (along <= lookahead))
    if len(ahead) == 0:
        ahead = np.array([min(1, len(path) - 1)])
    s = np.linspace(0.0, 1.0, 64)[None, :]
    pts = path[ahead]
    r, c, inside = bev.spec.to_cell(pts[:, :1] * s, pts[:, 1:] * s)
    clear = (found.passable[r, c] & inside).all(axis=1)
    k = int(ahead[np.flatnonzero(clear)[-1]]) if clear.any() else int(ahead[0])
    return float(path[k, 0]), float(path[k, 1])
