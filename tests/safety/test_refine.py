"""Waypoint refinement on synthetic depth: pass-through, pull-back, corner slide, fallbacks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.safety.refine import RefineParams, free_distance, refine_waypoint
from services.safety.synthetic import Box, default_intrinsics, render_depth
from shared.bev import BevBuilder

INTR = default_intrinsics()
RADIUS = 0.18


def bev_of(boxes: list[Box]):
    return BevBuilder().build(render_depth(boxes, intrinsics=INTR), INTR, 0.4)


def test_free_waypoint_passes_bit_exact() -> None:
    bev = bev_of([])
    wp = np.float32([1.7342917, -0.1234567])  # what a controller sends (float32 row)
    raw = (float(wp[0]), float(wp[1]))
    res = refine_waypoint(bev, raw)
    assert res.waypoint is raw or res.waypoint == raw
    assert (np.float32(res.waypoint[0]), np.float32(res.waypoint[1])) == (wp[0], wp[1])
    assert not res.refined and not res.stopped and res.reason == "free"


def test_wall_one_metre_ahead_pulls_waypoint_back() -> None:
    bev = bev_of([Box(1.0, 1.3, -5.0, 5.0)])
    res = refine_waypoint(bev, (2.0, 0.0))
    assert res.refined and res.reason == "pulled_back"
    x, y = res.waypoint
    assert y == pytest.approx(0.0, abs=1e-9)  # kept its own direction
    assert 0.4 <= x <= 1.0 - RADIUS
    # Golden: band = ceil(0.23 / 0.05) = 5 cells from the wall cell (0.95, 1.0], so the
    # last free sample (spacing 0.025 m) is 0.675 m.
    assert x == pytest.approx(0.675)


def test_waypoint_into_box_corner_slides_to_free_side() -> None:
    # Box front-left; its front-right corner sits at (0.55, 0.05). The waypoint aims just
    # inside the corner, so pulling back leaves too little; the free side is to the right.
    box = Box(0.55, 1.5, 0.05, 1.5)
    bev = bev_of([box])
    wp = (1.5, 0.2)
    direct = free_distance(bev, np.array([math.atan2(wp[1], wp[0])]), math.hypot(*wp))[0]
    assert direct < 0.4  # premise: along its own direction it is too short
    res = refine_waypoint(bev, wp)
    assert res.refined and res.reason == "slid" and not res.stopped
    x, y = res.waypoint
    assert math.atan2(y, x) < math.atan2(wp[1], wp[0])  # turned right, away from the box
    assert y < 0.05 - RADIUS or x < 0.55 - RADIUS  # ends clear of the grown box
    # The new segment really is free.
    assert free_distance(bev, np.array([math.atan2(y, x)]), math.hypot(x, y))[0] >= math.hypot(x, y)


def test_smallest_turn_wins_and_direction_is_kept_when_possible() -> None:
    bev = bev_of([Box(0.6, 0.9, -0.15, 0.15)])  # a post straight ahead
    res = refine_waypoint(bev, (2.0, 0.0), RefineParams(min_distance=0.5))
    assert res.reason == "slid"
    angle = math.degrees(math.atan2(res.waypoint[1], res.waypoint[0]))
    assert 0 < abs(angle) <= 60
    # No smaller offset would have worked.
    dist = free_distance(bev, np.radians(np.arange(-abs(angle) + 5, abs(angle), 5.0)), 2.0)
    assert np.all(dist < 0.5)


def test_facing_a_close_wall_turns_in_place_never_drives() -> None:
    bev = bev_of([Box(0.45, 0.8, -5.0, 5.0)])  # wall 0.45 m ahead: inside the margin
    res = refine_waypoint(bev, (2.0, 0.0))
    assert res.turn_in_place and res.reason == "turn_in_place"


def test_waypoint_behind_needs_no_translation() -> None:
    bev = bev_of([Box(0.45, 0.8, -5.0, 5.0)])
    res = refine_waypoint(bev, (-0.5, 0.4))
    assert res.reason == "rotate" and not res.refined


def test_waypoint_behind_with_the_intent_ahead_drives_the_path_toward_the_intent() -> None:
    """behind="path": a waypoint behind the robot while the intent lies ahead is replaced by
    the free path toward the intent (around the post in front, never into it); the intent
    behind, a waypoint square to the side (the heading search) or no intent at all still turn
    on the spot, and so does the paper's refinement (the parameters' default)."""
    bev = bev_of([Box(0.5, 0.9, -0.3, 0.3)])  # a post ahead, open on both sides
    behind = RefineParams(behind="path")
    res = refine_waypoint(bev, (-0.5, 0.4), behind, toward=math.radians(10.0))
    assert res.refined and res.reason == "behind_path" and not res.stopped
    x, y = res.waypoint
    assert x > 0.0  # forward, round the post
    assert free_distance(bev, np.array([math.atan2(y, x)]), math.hypot(x, y))[0] > 0.0
    for waypoint, toward in (((-0.5, 0.4), math.radians(150.0)), ((0.0, 0.5), 0.0)):
        assert refine_waypoint(bev, waypoint, behind, toward=toward).reason == "rotate"
    assert refine_waypoint(bev, (-0.5, 0.4), behind, toward=None).reason == "rotate"
    assert refine_waypoint(bev, (-0.5, 0.4), toward=0.0).reason == "rotate"
    walled = bev_of([Box(0.3, 0.8, -5.0, 5.0)])  # nothing ahead to drive to: turn as before
    assert refine_waypoint(walled, (-0.5, 0.4), behind, toward=0.0).reason == "rotate"


def test_no_open_direction_stops() -> None:
    bev = bev_of([])
    bev.blocked[:] = True
    bev.core[:] = True
    res = refine_waypoint(bev, (1.0, 0.0))
    assert res.stopped and res.reason == "no_free_space"


@pytest.mark.parametrize(
    ("waypoint", "toward", "turn_to"),
    [((1.0, 0.0), None, math.pi / 2), ((0.5, -0.5), None, -math.pi / 4), ((1.0, 0.0), -2.0, -2.0)],
)
def test_trapped_turn_turns_on_the_spot_toward_the_aim(waypoint, toward, turn_to) -> None:
    """With nothing free anywhere, trapped="turn" turns on the spot (it never translates):
    toward the intent when given, else the waypoint's side, left when that is dead ahead."""
    bev = bev_of([])
    bev.blocked[:] = True
    bev.core[:] = True
    res = refine_waypoint(bev, waypoint, RefineParams(trapped="turn"), toward=toward)
    assert not res.stopped and res.turn_in_place and res.reason == "trapped_turn"
    assert math.atan2(res.waypoint[1], res.waypoint[0]) == pytest.approx(turn_to)


def test_robot_inside_margin_may_leave_away_from_the_wall_but_not_toward_it() -> None:
    bev = bev_of([Box(0.24, 0.8, -5.0, 5.0)])  # 0.24 m > radius: in the margin, no contact
    r, c, _ = bev.spec.to_cell(np.array([0.0]), np.array([0.0]))
    assert bev.blocked[r, c][0] and not bev.core[r, c][0]
    toward, along, away = free_distance(bev, np.array([0.0, -0.3, math.pi]), 1.0)
    assert toward == 0.0 and along == 0.0
    assert away >= 0.3  # leaves the margin, then the assumed-free blind disc


def test_non_finite_waypoint_is_an_error() -> None:
    with pytest.raises(ValueError, match="finite"):
        refine_waypoint(bev_of([]), (math.nan, 0.0))


def test_turn_in_place_keeps_turning_toward_the_intent_not_to_the_more_open_side() -> None:
    # The intent points 83 deg left; the left is walled off, a gap 35-50 deg left is open for
    # 0.6 m, the right is wide open. Turning right (most open) made the robot rock left-right.
    bev = bev_of([])
    x, y = bev.spec.centers()
    ang, rng = np.degrees(np.arctan2(y, x)), np.hypot(x, y)
    gap = (ang >= 35) & (ang < 50)
    wall = (((ang >= 0) & ~gap) & (rng > 0.3)) | (gap & (rng > 0.6 + RADIUS))
    bev.blocked[:] = wall
    bev.core[:] = wall
    res = refine_waypoint(bev, (0.2, 1.7), RefineParams(search_deg=30.0))
    assert res.turn_in_place and res.reason == "turn_in_place"
    turn = math.degrees(math.atan2(res.waypoint[1], res.waypoint[0]))
    assert 35 <= turn < 50, turn  # toward the intent's side


def test_open_direction_straight_ahead_is_driven_not_turned_to() -> None:
    # Wall on the left 0.3 m away, the intent 70 deg left into it (a door further back):
    # every direction the side search tries is blocked, and the nearest open one is straight
    # ahead. Turning in place toward it left the robot standing still for the whole episode.
    bev = bev_of([])
    x, y = bev.spec.centers()
    wall = y > 0.3 - RADIUS - 0.05
    bev.blocked[:] = wall
    bev.core[:] = y > 0.3 - RADIUS
    res = refine_waypoint(bev, (0.5, 1.4))
    assert res.reason == "detour" and not res.turn_in_place and not res.stopped
    dx, dy = res.waypoint
    assert dx >= 0.4 and abs(math.degrees(math.atan2(dy, dx))) <= 30
