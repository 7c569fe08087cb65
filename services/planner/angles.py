"""Angle helpers shared by the planner's intent and the intent sources."""

from __future__ import annotations

import math


def wrap(angle: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def bearing(pose: tuple[float, float, float], x: float, y: float) -> float:
    """Paper eq. 4: phi = atan2(y - y_t, x - x_t) - theta_t, wrapped; robot frame."""
    return wrap(math.atan2(y - pose[1], x - pose[0]) - pose[2])


def world_to_robot(heading: float, pose: tuple[float, float, float]) -> float:
    """A world heading (rad, CCW from +x) as an angle in the robot frame at `pose`."""
    return wrap(heading - pose[2])


def robot_to_world(angle: float, pose: tuple[float, float, float]) -> float:
    return wrap(angle + pose[2])


def unit(angle: float) -> tuple[float, float]:
    """(cos, sin) of an angle: the intent vector z."""
    return (math.cos(angle), math.sin(angle))
