"""Planar geometry in the conventions of docs/architecture.md: one angle wrap, and frame
transforms with distinct names for headings (scalars) and point arrays.

Robot frame: x forward, y left; yaw counter-clockwise from world +x, radians."""

from __future__ import annotations

import math

import numpy as np

Pose = tuple[float, float, float]  # (x, y, yaw) in world metres / radians


def wrap_angle(angle):
    """Angle(s) wrapped to [-pi, pi); works on floats and numpy arrays alike."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def bearing(pose: Pose, x: float, y: float) -> float:
    """Paper eq. 4: phi = atan2(y - y_t, x - x_t) - theta_t, wrapped; robot frame."""
    return wrap_angle(math.atan2(y - pose[1], x - pose[0]) - pose[2])


def heading_world_to_robot(heading: float, pose: Pose) -> float:
    """A world heading (rad, CCW from +x) as an angle in the robot frame at `pose`."""
    return wrap_angle(heading - pose[2])


def heading_robot_to_world(angle: float, pose: Pose) -> float:
    return wrap_angle(angle + pose[2])


def unit(angle: float) -> tuple[float, float]:
    """(cos, sin) of an angle: the intent vector z."""
    return (math.cos(angle), math.sin(angle))


def points_robot_to_world(xy: np.ndarray, pose: Pose) -> np.ndarray:
    """(N, 2) robot-frame points at `pose` -> (N, 2) world points."""
    x, y, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([x + c * xy[:, 0] - s * xy[:, 1], y + s * xy[:, 0] + c * xy[:, 1]], axis=1)


def points_world_to_robot(xy: np.ndarray, pose: Pose) -> np.ndarray:
    """(N, 2) world points -> (N, 2) in the robot frame at `pose`."""
    x, y, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    dx, dy = xy[:, 0] - x, xy[:, 1] - y
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=1)
