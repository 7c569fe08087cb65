"""Control law of ObjectReact: from the executed waypoint (dx, dy) in the
robot frame, w = clip(k_w atan2(dy, dx), +-w_max), v = clip(k_v dx, 0, v_max), with light
exponential smoothing. Pure: returns exactly what is sent to the base."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Limits:
    k_v: float = 1.0
    k_w: float = 1.0
    v_max: float = 0.5
    w_max: float = 1.0
    smoothing: float = 0.5  # weight of the new command, 1.0 = no smoothing
    behind_deg: float = 120.0  # a waypoint further round than this keeps the current turn
    reverse_deg: float = 45.0  # rotating in place, a reversal beyond this keeps the turn


def control_law(
    waypoint: tuple[float, float],
    previous: tuple[float, float] = (0.0, 0.0),
    limits: Limits | None = None,
    turn_in_place: bool = False,
    keep_turn: bool = True,
) -> tuple[float, float]:
    """(v, w) for `waypoint`, smoothed against the previous command.

    Speed-ups are smoothed, slow-downs are not: smoothing must never delay braking, because
    the refined waypoint's distance is the free space left ahead. No reversing: the camera
    only sees forward.

    A waypoint behind the robot (bearing beyond +-`behind_deg`) keeps the turn direction
    already under way: its bearing flips sign across +-180 deg with every small heading
    change, and following the sign rocked the robot left-right on the spot for good. Likewise
    while rotating in place, a request to turn back the other way by more than
    `reverse_deg` keeps the turn under way (the safety layer's open side and the
    controller's side can alternate); small overshoots are corrected as usual. The caller
    clears `keep_turn` once the robot has spun a full turn on the spot, so a turn it keeps
    can never become an endless spin."""
    lim = limits or Limits()
    dx, dy = waypoint
    v_new = 0.0 if turn_in_place else min(max(lim.k_v * dx, 0.0), lim.v_max)
    bearing = 0.0 if dx == 0.0 and dy == 0.0 else math.atan2(dy, dx)
    v_prev, w_prev = previous
    keep = math.radians(lim.reverse_deg if v_new == 0.0 and v_prev == 0.0 else lim.behind_deg)
    if keep_turn and abs(bearing) > keep and bearing * w_prev < 0.0:
        bearing -= math.copysign(2.0 * math.pi, bearing)  # the same heading, the other way
    w_new = min(max(lim.k_w * bearing, -lim.w_max), lim.w_max)
    a = lim.smoothing
    v = v_new if v_new <= v_prev else v_prev + a * (v_new - v_prev)
    w = w_prev + a * (w_new - w_prev)
    return float(min(max(v, 0.0), lim.v_max)), float(min(max(w, -lim.w_max), lim.w_max))
