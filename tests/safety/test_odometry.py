"""Odometry for the obstacle memory when frames carry no pose (estimated perception): the
unicycle arc of the commanded (v, w), a reset when time goes back, and a safety service in
odometry mode that decides the same whatever pose the frames claim."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.safety.config import SafetyConfig
from services.safety.logic import SafetyLogic
from services.safety.memory import ObstacleMemory, Odometry
from shared import keys
from shared.messages import CameraFrame, Waypoints
from shared.messages import Odometry as BaseOdometry


def test_straight_arc_and_reset():
    o = Odometry()
    assert o.advance(10.0, 0.5, 0.0) == (0.0, 0.0, 0.0)  # the first stamp is the origin
    x, y, th = o.advance(12.0, 0.5, 0.0)
    assert (x, y, th) == pytest.approx((1.0, 0.0, 0.0))
    o = Odometry()
    o.advance(0.0, 0.0, 0.0)
    x, y, th = o.advance(math.pi, 0.5, 0.5)  # a quarter circle of radius 1 to the left
    assert (x, y, th) == pytest.approx((1.0, 1.0, math.pi / 2), abs=1e-9)
    x, y, th = o.advance(2 * math.pi, 0.5, 0.5)  # another: half a circle in all
    assert (x, y, th) == pytest.approx((0.0, 2.0, math.pi), abs=1e-9)
    assert o.advance(1.0, 0.5, 0.0) == (0.0, 0.0, 0.0)  # time went back: a new frame


def test_memory_follows_odometry_while_driving():
    o, mem = Odometry(), ObstacleMemory(horizon_s=5.0)
    mem.add(np.array([[2.0, 0.0]]), o.advance(0.0, 0.0, 0.0), 0.0)  # seen 2 m ahead
    pose = o.advance(1.0, 0.5, 0.0)  # drove 0.5 m straight
    np.testing.assert_allclose(mem.recall(pose, 1.0), [[1.5, 0.0]], atol=1e-9)


def _frame(seq: int, pose) -> CameraFrame:
    depth = np.full((60, 80), 3.0, np.float32)
    depth[:, 30:50] = 1.0  # something ahead
    return CameraFrame(
        robot_id="robot0",
        seq=seq,
        stamp=seq * 0.1,
        depth=depth,
        instances=np.zeros((60, 80), np.int32),
        intrinsics=(40.0, 40.0, 40.0, 30.0),
        pose=pose,
    )


def _wp(seq: int) -> Waypoints:
    w = np.zeros((5, 4), np.float32)
    w[:, 0], w[:, 2] = np.linspace(0.2, 1.0, 5), 1.0
    w[:, 1] = 0.3
    return Waypoints(robot_id="robot0", seq=seq, stamp=seq * 0.1, waypoints=w)


def _commands(pose_source: str) -> list[list[tuple[float, float]]]:
    """Safety's commands for the same frames and waypoints, once with frames claiming the
    origin as their pose and once with noisy poses."""
    cfg = SafetyConfig(pose_source=pose_source, max_age_s=0)
    rng = np.random.default_rng(0)
    runs = []
    for claimed in ("zeros", "noise"):
        logic = SafetyLogic(cfg)
        cmds = []
        for seq in range(1, 25):
            pose = (0.0, 0.0, 0.0) if claimed == "zeros" else tuple(rng.normal(0, 5, 3))
            logic.handle(keys.FRAME, _frame(seq, pose), seq * 0.1)
            out = logic.handle(keys.WAYPOINTS, _wp(seq), seq * 0.1)
            cmds += [(round(m.v, 9), round(m.w, 9)) for _k, m in out]
        runs.append(cmds)
    return runs


def test_odometry_mode_ignores_the_pose_frames_claim():
    runs = _commands("odometry")
    assert runs[0] and runs[0] == runs[1]


def test_frame_mode_does_read_the_pose():
    """The control for the test above: with the frame's pose, noisy poses move the memory
    and change what safety decides."""
    runs = _commands("frame")
    assert runs[0] != runs[1]


def test_frames_without_a_pose_switch_the_memory_to_odometry(caplog):
    """A camera without a pose (a real robot's, or the simulator's without truth): safety in
    its default mode decides exactly as it does in odometry mode, and says so once."""
    logic = SafetyLogic(SafetyConfig(max_age_s=0))
    cmds = []
    with caplog.at_level("WARNING", logger="intentreact.safety"):
        for seq in range(1, 25):
            logic.handle(keys.FRAME, _frame(seq, None), seq * 0.1)
            out = logic.handle(keys.WAYPOINTS, _wp(seq), seq * 0.1)
            cmds += [(round(m.v, 9), round(m.w, 9)) for _k, m in out]
    assert cmds == _commands("odometry")[0]
    said = [r for r in caplog.records if "obstacle memory follows odometry" in r.getMessage()]
    assert len(said) == 1


def test_the_bases_own_odometry_moves_the_memory_where_it_comes():
    """A base that publishes its odometry (base/odom): the memory follows the motion it
    measured, not the commands (none were sent here); switched off, the commands again."""
    odom = [(0.0, 0.0, 0.0), (0.5, 0.0, 0.0), (0.5, 0.0, math.pi / 2)]
    poses = {}
    for use in (True, False):
        logic = SafetyLogic(SafetyConfig(max_age_s=0, base_odometry=use))
        for seq, pose in enumerate(odom, start=1):
            logic.handle(keys.ODOM, BaseOdometry(seq=seq, stamp=seq * 0.1, pose=pose), seq * 0.1)
            logic.handle(keys.FRAME, _frame(seq, None), seq * 0.1)
        poses[use] = logic.odometry.pose
        assert logic.stats_extra()["motion_from"] == ({"odometry": 2} if use else {"commands": 2})
    assert poses[True] == pytest.approx((0.5, 0.0, math.pi / 2))
    assert poses[False] == (0.0, 0.0, 0.0)
