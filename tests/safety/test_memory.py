"""Blind-zone policy: obstacles seen a moment ago stay in the grid, registered by pose."""

from __future__ import annotations

import math

import numpy as np

from services.safety.memory import ObstacleMemory
from services.safety.refine import refine_waypoint
from services.safety.synthetic import Box, default_intrinsics, render_depth
from shared.bev import OBSTACLE, BevBuilder
from shared.geometry import points_robot_to_world as robot_to_world
from shared.geometry import points_world_to_robot as world_to_robot

INTR = default_intrinsics()
LOW_BOX_WORLD = (1.0, 1.1, -0.2, 0.2, 0.07)  # 7 cm high: invisible once under the lowest ray


def frame(pose: tuple[float, float, float]) -> np.ndarray:
    """Depth of the low box seen from `pose` (only pure translations along x are used)."""
    x0, x1, y0, y1, top = LOW_BOX_WORLD
    assert pose[2] == 0.0 and pose[1] == 0.0
    return render_depth([Box(x0 - pose[0], x1 - pose[0], y0, y1, top)], intrinsics=INTR)


def test_pose_transforms_are_inverse() -> None:
    pts = np.array([[1.0, 0.5], [-2.0, 3.0]])
    pose = (0.3, -1.2, 2.1)
    assert np.allclose(world_to_robot(robot_to_world(pts, pose), pose), pts)
    assert np.allclose(robot_to_world(np.array([[1.0, 0.0]]), (0, 0, math.pi / 2)), [[0, 1]])


def test_low_box_in_blind_zone_still_blocks_thanks_to_memory() -> None:
    builder = BevBuilder()
    near_pose = (0.85, 0.0, 0.0)  # box now 0.15..0.25 m ahead: under the camera's lowest ray
    blind = builder.build(frame(near_pose), INTR, 0.4)
    assert not (blind.state == OBSTACLE).any()  # premise: the camera cannot see it
    assert refine_waypoint(blind, (1.0, 0.0)).reason == "free"  # without memory: would drive in

    memory = ObstacleMemory(horizon_s=2.0)
    for t, x in enumerate([0.0, 0.3, 0.6]):  # approach, seeing the box
        bev = builder.build(frame((x, 0.0, 0.0)), INTR, 0.4, memory.recall((x, 0, 0), t * 0.1))
        memory.add(bev.obstacle_xy, (x, 0.0, 0.0), t * 0.1)
    bev = builder.build(frame(near_pose), INTR, 0.4, memory.recall(near_pose, 0.3))
    res = refine_waypoint(bev, (1.0, 0.0))
    assert res.reason != "free" and (res.turn_in_place or res.waypoint[0] < 0.1)


def test_memory_is_registered_by_pose_and_forgets() -> None:
    memory = ObstacleMemory(horizon_s=1.0)
    memory.add(np.array([[1.0, 0.0]]), (0.0, 0.0, 0.0), stamp=10.0)
    # Turned 90 deg left in place: the point is now on the robot's right.
    assert np.allclose(memory.recall((0.0, 0.0, math.pi / 2), 10.5), [[0.0, -1.0]])
    assert len(memory.recall((0.0, 0.0, 0.0), 11.2)) == 0  # older than the horizon
    memory.add(np.array([[1.0, 0.0]]), (0.0, 0.0, 0.0), stamp=20.0)
    memory.add(np.array([[2.0, 0.0]]), (0.0, 0.0, 0.0), stamp=5.0)  # time went back: reset
    assert np.allclose(memory.recall((0.0, 0.0, 0.0), 5.0), [[2.0, 0.0]])


def test_current_view_overrides_memory() -> None:
    builder = BevBuilder()
    ghost = np.array([[1.5, 0.0]])  # remembered, but the camera now sees free floor there
    bev = builder.build(render_depth([], intrinsics=INTR), INTR, 0.4, ghost)
    assert not (bev.state == OBSTACLE).any()


def test_floor_memory_registers_by_pose_keeps_frames_apart_and_forgets() -> None:
    from services.safety.memory import FloorMemory

    mem = FloorMemory(horizon_s=5.0, min_gap_s=0.2)
    mem.add(np.array([[1.0, 0.0]]), np.array([[2.0, 0.0]]), (0.0, 0.0, 0.0), stamp=10.0)
    mem.add(np.array([[9.0, 9.0]]), np.zeros((0, 2)), (0.0, 0.0, 0.0), stamp=10.1)  # too soon
    free, obst = mem.recall((0.0, 0.0, math.pi / 2), 12.0)  # turned 90 deg left: on the right
    assert np.allclose(free, [[0.0, -1.0]]) and np.allclose(obst, [[0.0, -2.0]])
    assert len(mem.recall((0.0, 0.0, 0.0), 15.1)[0]) == 0  # older than the horizon
    mem.add(np.array([[1.0, 0.0]]), np.zeros((0, 2)), (0.0, 0.0, 0.0), stamp=20.0)
    mem.add(np.array([[3.0, 0.0]]), np.zeros((0, 2)), (0.0, 0.0, 0.0), stamp=4.0)  # reset
    assert np.allclose(mem.recall((0.0, 0.0, 0.0), 4.0)[0], [[3.0, 0.0]])
    off = FloorMemory(horizon_s=0.0)
    off.add(np.array([[1.0, 0.0]]), np.zeros((0, 2)), (0.0, 0.0, 0.0), stamp=1.0)
    assert len(off) == 0


def test_floor_memory_never_recalled_stays_within_its_horizon() -> None:
    """The floor is recalled only when the robot plans an escape; between escapes (a whole
    episode, a day of driving) it kept every frame it was given."""
    from services.safety.memory import FloorMemory

    mem = FloorMemory(horizon_s=20.0, min_gap_s=0.2)
    pts = np.zeros((500, 2))
    for k in range(3000):  # 10 minutes at 5 Hz, never recalled
        mem.add(pts + k, pts, (0.0, 0.0, 0.0), stamp=1000.0 + 0.2 * k)
    assert len(mem) <= 2 * len(pts) * (20.0 / 0.2 + 1)
    fresh = FloorMemory(horizon_s=20.0, min_gap_s=0.2)
    for k in range(2800, 3000):  # only the last 40 s of frames
        fresh.add(pts + k, pts, (0.0, 0.0, 0.0), stamp=1000.0 + 0.2 * k)
    now = 1000.0 + 0.2 * 2999
    for a, b in zip(mem.recall((0, 0, 0), now), fresh.recall((0, 0, 0), now), strict=True):
        assert np.array_equal(a, b)  # what is recalled is the same


def test_remembered_floor_fills_only_what_the_frame_does_not_see() -> None:
    from shared.bev import FREE, INFLATED, UNKNOWN

    builder = BevBuilder()
    wall = builder.build(render_depth([Box(0.6, 0.8, -5.0, 5.0)], intrinsics=INTR), INTR, 0.4)
    sp = wall.spec
    left = sp.to_cell(np.array([0.2]), np.array([2.0]))  # beside the robot: out of view
    beyond = sp.to_cell(np.array([2.0]), np.array([0.0]))  # behind the wall: unseen
    ahead = sp.to_cell(np.array([0.45]), np.array([0.0]))  # seen: inflated, near the wall
    for r, c, _ in (left, beyond):
        assert wall.state[r, c][0] == UNKNOWN and wall.blocked[r, c][0]
    assert wall.state[ahead[0], ahead[1]][0] == INFLATED
    free = np.array([[0.2, 2.0], [2.0, 0.0], [0.45, 0.0]])
    ghost = np.array([[2.0, 0.0]])  # an obstacle remembered where floor is remembered too
    filled = builder.filled(wall, free, ghost)
    r, c, _ = left
    assert filled.state[r, c][0] == FREE and not filled.blocked[r, c][0]
    r, c, _ = beyond
    assert filled.blocked[r, c][0] and filled.core[r, c][0]  # the obstacle wins
    assert filled.state[ahead[0], ahead[1]][0] == INFLATED  # what the frame sees stays
    assert (filled.state != UNKNOWN).sum() > (wall.state != UNKNOWN).sum()
    assert wall.state[left[0], left[1]][0] == UNKNOWN  # the frame's own grid is not touched
