"""Geodesic expert against an analytic L-shaped corridor."""

import math

import numpy as np
import pytest

from services.sim.geodesic import Geodesic, path_length
from services.sim.shapes import Box2, Room, Scene

R = 0.18


def l_corridor() -> Scene:
    """Horizontal arm x in [0, 6], y in [0, 1]; vertical arm x in [5, 6], y in [0, 6]."""
    t = 0.1
    walls = [
        Box2(-t, -t, 6 + t, 0),  # bottom
        Box2(-t, -t, 0, 1 + t),  # left end
        Box2(6, -t, 6 + t, 6 + t),  # right
        Box2(-t, 1, 5, 1 + t),  # top of horizontal arm
        Box2(5 - t, 1, 5, 6 + t),  # left of vertical arm
        Box2(5, 6, 6 + t, 6 + t),  # top end
    ]
    rooms = [Room("h", Box2(0, 0, 6, 1)), Room("v", Box2(5, 0, 6, 6))]
    return Scene(seed=-1, bounds=Box2(-t, -t, 6 + t, 6 + t), walls=walls, doors=[], rooms=rooms)


def analytic(a: np.ndarray, b: np.ndarray, corner: np.ndarray, r: float) -> float:
    """Shortest path a -> b wrapping a disc of radius r around the convex corner."""
    va, vb = a - corner, b - corner
    da, db = np.linalg.norm(va), np.linalg.norm(vb)
    ang = lambda v: math.atan2(v[1], v[0]) % (2 * math.pi)  # noqa: E731
    # angle from a's direction counter-clockwise to b's, through the free side (270 deg here)
    gamma = (ang(vb) - ang(va)) % (2 * math.pi)
    wrap = gamma - math.acos(r / da) - math.acos(r / db)
    return math.sqrt(da**2 - r**2) + math.sqrt(db**2 - r**2) + r * wrap


def test_l_corridor_within_5_percent() -> None:
    geo = Geodesic(l_corridor(), resolution=0.05, robot_radius=R)
    a, b = np.array([0.5, 0.5]), np.array([5.5, 5.5])
    expected = analytic(a, b, np.array([5.0, 1.0]), R)
    assert expected == pytest.approx(9.3054, abs=1e-3)  # longer than via the bare corner (9.056)
    got = geo.distance(a, b)
    assert got == pytest.approx(expected, rel=0.05)
    path = geo.path(a, b)
    assert path_length(path) == pytest.approx(got, rel=1e-9)
    assert np.linalg.norm(path[0] - a) < 0.05 and np.linalg.norm(path[-1] - b) < 0.05
    assert geo.distance(a, b) == pytest.approx(geo.distance(b, a))


def test_walls_block_and_inflation() -> None:
    geo = Geodesic(l_corridor(), resolution=0.05, robot_radius=R)
    # a cell 0.1 m from a wall is inside the inflated margin, so not free
    r, c = geo.occupancy.to_cell(np.array([3.0, 0.1]))[0]
    assert not geo.free[r, c]
    r, c = geo.occupancy.to_cell(np.array([3.0, 0.5]))[0]
    assert geo.free[r, c]
    field = geo.distance_field((0.5, 0.5))
    assert np.isinf(field[~geo.free]).all()
