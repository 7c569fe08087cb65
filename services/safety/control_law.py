"""Control law of DESIGN.md 3 (ObjectReact): from the executed waypoint (dx, dy) in the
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


def control_law(
    waypoint: tuple[float, float],
    previous: tuple[float, float] = (0.0, 0.0),
    limits: Limits | None = None,
    turn_in_place: bool = False,
) -> tuple[float, float]:
    """(v, w) for `waypoint`, smoothed against the previous command.

    Speed-ups are smoothed, slow-downs are not: smoothing must never delay braking, because
    the refined waypoint's distance is the free space left ahead. No reversing: the camera
    only sees forward."""
    lim = limits or Limits()
    dx, dy = waypoint
    w_raw = 0.0 if dx == 0.0 and dy == 0.0 else lim.k_w * math.atan2(dy, dx)
    w_new = min(max(w_raw, -lim.w_max), lim.w_max)
    v_new = 0.0 if turn_in_place else min(max(lim.k_v * dx, 0.0), lim.v_max)
    v_prev, w_prev = previous
    a = lim.smoothing
    v = v_new if v_new <= v_prev else v_prev + a * (v_new - v_prev)
    w = w_prev + a * (w_new - w_prev)
    return float(min(max(v, 0.0), lim.v_max)), float(min(max(w, -lim.w_max), lim.w_max))
