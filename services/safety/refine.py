"""Feasibility-aware waypoint refinement (paper III-D) on a `Bev` grid.

Order of preference, so the controller's intent survives wherever it is safe:
1. the waypoint and the straight segment to it are free -> returned unchanged (bit-exact);
2. pulled back to the farthest free point along its own direction, if that is still at
   least `min_distance` away;
3. the nearest direction within +-`search_deg` (smallest angular change first; between the
   two sides, the more open one) that is free for `min_distance`;
4. nothing feasible: turn in place toward the open direction closest to the intent (a round
   base can always rotate on the spot), else the most open one; stop when none is open.
   When that direction is already within +-`drive_deg` of straight ahead, drive along it
   (a detour) instead: turning toward it would not move the robot at all.
Optionally (`path_fallback`), the shortest free path on the grid toward the waypoint's
direction, or the one given (`toward`: the safety service passes the intent's), is tried
before step 4 ("stuck") or before step 3 ("blocked", the service's default): it finds the
opening beside a door jamb that no straight direction near the waypoint reaches. These
parameters' own default, "off", is the paper's refinement alone.
Waypoints with x <= 0 ask for no forward motion (the control law gives v = 0); they pass
unchanged because rotating in place cannot hit anything. Optionally (`behind="path"`, the
safety service's default), a waypoint behind the robot (x < 0) while the intent still lies
within +-`behind_deg` of straight ahead is replaced by the free path toward the intent: a
controller whose waypoint flips behind the robot each time it turns toward it otherwise
drives back and forth over the same metre. A waypoint square to the side (x = 0: the
controller's heading search) always turns on the spot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from services.safety.local_path import PathParams, path_toward, steer_point
from shared.bev import Bev


@dataclass(frozen=True)
class RefineParams:
    min_distance: float = 0.4
    search_deg: float = 60.0
    search_step_deg: float = 5.0
    turn_step_deg: float = 10.0
    turn_probe: float = 1.0  # how far to look when choosing the most open direction
    drive_deg: float = 30.0  # open directions this near straight ahead are driven, not turned to
    path_fallback: Literal["off", "stuck", "blocked"] = "off"
    # nothing free within turn_probe in any direction: hold still ("stop") or turn on the spot
    # toward the aim ("turn"; a round base turns within its own footprint, and the turn
    # shows the camera what lies beside it)
    trapped: Literal["stop", "turn"] = "stop"
    # a waypoint behind the robot: "rotate" toward it, or "path": the free path toward the
    # intent where that lies within +-behind_deg of straight ahead (else rotate)
    behind: Literal["rotate", "path"] = "rotate"
    behind_deg: float = 90.0
    path: PathParams = field(default_factory=PathParams)
    lookahead: float = 1.0  # on a path: steer at the farthest point this far along it, in sight


@dataclass(frozen=True)
class Refinement:
    """What to execute. `turn_in_place`: rotate toward `waypoint` without translating;
    `stopped`: neither translate nor rotate."""

    waypoint: tuple[float, float]
    refined: bool
    stopped: bool
    turn_in_place: bool
    # free | rotate | pulled_back | slid | path | detour | turn_in_place | trapped_turn |
    # no_free_space
    reason: str


def free_distance(bev: Bev, angles: np.ndarray, max_dist: float) -> np.ndarray:
    """(A,) distances the robot centre can travel straight along each angle, up to max_dist."""
    angles = np.atleast_1d(np.asarray(angles, np.float64))
    n = max(1, int(math.ceil(max_dist / (bev.spec.cell / 2))))
    t = np.linspace(0.0, max_dist, n + 1)  # (S,)
    x = np.cos(angles)[:, None] * t[None, :]  # (A, S)
    y = np.sin(angles)[:, None] * t[None, :]
    return free_prefix(bev, x, y, np.broadcast_to(t, x.shape))


def free_prefix(bev: Bev, x: np.ndarray, y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(A,) free length of A sampled paths (A, S) starting at the robot, with path length t.

    A robot already inside the safety margin (`blocked` but not `core`) may leave it: leading
    margin cells are passable along a path that exits the margin before touching `core`."""
    a, n1 = x.shape
    r, c, inside = bev.spec.to_cell(x, y)
    blocked = bev.blocked[r, c] | ~inside
    core = bev.core[r, c] & inside
    lead = np.logical_and.accumulate(blocked, axis=1)  # still in the margin we started in
    bad = core | (blocked & ~lead)
    has_bad = bad.any(axis=1)
    first_bad = np.where(has_bad, bad.argmax(axis=1), n1)
    rows = np.arange(a)
    out = np.where(first_bad >= 1, t[rows, np.maximum(first_bad - 1, 0)], 0.0)
    out = np.where(has_bad, out, t[:, -1])
    trapped = lead[rows, np.minimum(first_bad, n1 - 1)] & has_bad  # hit core in the margin
    trapped |= lead[:, -1]  # never leaves the margin
    return np.where(trapped, 0.0, out)


def refine_waypoint(
    bev: Bev,
    waypoint: tuple[float, float],
    params: RefineParams | None = None,
    toward: float | None = None,
) -> Refinement:
    """Make `waypoint` (robot frame, metres) feasible on `bev`; see the module docstring.
    `toward`: the robot-frame direction the free-path fallback heads for (the intent's, say);
    None: the waypoint's own."""
    p = params or RefineParams()
    x, y = waypoint
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"waypoint {waypoint}: must be finite")
    if x <= 0.0:
        if (
            p.behind == "path"
            and x < 0.0
            and toward is not None
            and abs(toward) <= math.radians(p.behind_deg)
            and (found := follow_path(bev, toward, p, "behind_path")) is not None
        ):
            return found
        return Refinement(waypoint, False, False, False, "rotate")
    dist, theta = math.hypot(x, y), math.atan2(y, x)
    along = float(free_distance(bev, np.array([theta]), dist)[0])
    if along >= dist:
        return Refinement(waypoint, False, False, False, "free")
    if along >= p.min_distance:
        return Refinement(_point(theta, along), True, False, False, "pulled_back")

    aim = theta if toward is None else toward
    if p.path_fallback == "blocked" and (found := follow_path(bev, aim, p)) is not None:
        return found
    k = int(p.search_deg // p.search_step_deg)
    steps = np.arange(1, k + 1, dtype=np.float64) * math.radians(p.search_step_deg)
    offsets = np.concatenate([steps, -steps])
    dists = free_distance(bev, theta + offsets, dist)
    need = min(p.min_distance, dist)
    order = np.lexsort((-dists, np.abs(offsets)))  # smallest turn first, then the more open
    for i in order:
        if dists[i] >= need:
            return Refinement(_point(theta + offsets[i], dists[i]), True, False, False, "slid")

    if p.path_fallback == "stuck" and (found := follow_path(bev, aim, p)) is not None:
        return found
    n_turn = int(round(360.0 / p.turn_step_deg))
    around = theta + np.arange(n_turn) * math.radians(p.turn_step_deg)
    # atan2(sin, cos), not shared.geometry.wrap_angle: the two differ in the last bit, and
    # the modulo wrap moved 21 of 192 benchmark rows' travelled distance by 1e-15 m
    around = np.arctan2(np.sin(around), np.cos(around))
    open_d = free_distance(bev, around, p.turn_probe)
    if open_d.max() <= 0.0:
        if p.trapped == "turn":
            # toward the aim; an aim within one turn step of straight ahead would not turn
            side = (
                aim if abs(aim) > math.radians(p.turn_step_deg) else math.copysign(math.pi / 2, aim)
            )
            return Refinement(_point(side, p.min_distance), True, False, True, "trapped_turn")
        return Refinement((0.0, 0.0), True, True, False, "no_free_space")
    change = np.abs(np.arctan2(np.sin(around - theta), np.cos(around - theta)))
    # Turn toward the open direction closest to the intent, so the robot keeps turning the
    # way the controller wants instead of flipping to whichever side is more open (which
    # made it rock left-right on the spot); only when nothing is open enough, the most open.
    open_enough = open_d >= min(p.min_distance, p.turn_probe)
    if open_enough.any():
        best = int(np.flatnonzero(open_enough)[np.argmin(change[open_enough])])
    else:
        best = int(np.lexsort((change, -open_d))[0])
    if abs(around[best]) <= math.radians(p.drive_deg) and open_d[best] >= p.min_distance:
        # Already (nearly) facing it: rotating toward it would leave the robot standing still
        # for good, with the intent behind a wall; drive the detour instead.
        return Refinement(_point(around[best], open_d[best]), True, False, False, "detour")
    return Refinement(_point(around[best], open_d[best]), True, False, True, "turn_in_place")


def follow_path(bev: Bev, theta: float, p: RefineParams, reason: str = "path") -> Refinement | None:
    """Steer along the free path toward `theta`; turn on the spot first while the point to
    steer at lies more than 2 * `drive_deg` off the heading. None: no such path."""
    found = path_toward(bev, theta, p.path)
    if found is None:
        return None
    x, y = steer_point(bev, found, p.lookahead)
    turn = abs(math.atan2(y, x)) > math.radians(2.0 * p.drive_deg)
    return Refinement((x, y), True, False, turn, reason)


def _point(angle: float, dist: float) -> tuple[float, float]:
    return (float(dist * math.cos(angle)), float(dist * math.sin(angle)))
