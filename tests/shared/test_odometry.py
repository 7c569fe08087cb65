"""The robot's motion between frames from the base's odometry: poses composed and
differenced exactly, an arc read as (turned, moved) that lands where the arc does, and the
pose a frame takes is the nearest fresh one of its own episode."""

from __future__ import annotations

import math

import pytest

from shared.messages import Odometry
from shared.odometry import MAX_AGE_S, FrameMotion, arc, compose, relative, turned_moved


def test_relative_and_compose_are_inverse():
    a, b = (1.0, -2.0, 2.5), (-0.3, 0.7, -2.9)
    d = relative(a, b)
    x, y, th = compose(a, d)
    assert (x, y) == pytest.approx(b[:2])
    assert math.remainder(th - b[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    assert relative((0.0, 0.0, math.pi / 2), (0.0, 1.0, math.pi / 2)) == pytest.approx(
        (1.0, 0.0, 0.0)  # one metre ahead of a robot facing +y
    )


@pytest.mark.parametrize(("v", "w"), [(0.4, 0.0), (0.4, 0.9), (0.3, -1.0), (-0.2, 0.5), (0, 1)])
def test_an_arc_read_as_turned_and_moved_lands_where_the_arc_does(v, w):
    start = (2.0, 1.0, 0.7)
    end = arc(start, v, w, 0.5)
    turned, moved = turned_moved(relative(start, end))
    assert turned == pytest.approx(w * 0.5)
    assert math.copysign(1.0, moved) == math.copysign(1.0, v) or moved == 0.0
    # what the estimated perception does with them: along the heading half way round
    heading = start[2] + turned / 2
    landed = (start[0] + moved * math.cos(heading), start[1] + moved * math.sin(heading))
    assert landed == pytest.approx(end[:2], abs=1e-12)


def _odom(stamp: float, pose, episode: str = "e") -> Odometry:
    return Odometry(stamp=stamp, pose=pose, episode_id=episode)


def test_frames_take_the_nearest_fresh_pose_of_their_episode():
    m = FrameMotion()
    m.odometry(_odom(0.0, (0.0, 0.0, 0.0)))
    assert m.between(0.0, "e") is None  # the first: nothing to difference yet
    m.odometry(_odom(0.1, (0.1, 0.0, 0.0)))
    m.odometry(_odom(0.2, (0.2, 0.0, 0.1)))
    m.odometry(_odom(0.3, (0.3, 0.0, 0.2)))  # published after the frame it is nearest
    assert m.between(0.21, "e") == pytest.approx(relative((0, 0, 0), (0.2, 0.0, 0.1)))
    # a lost message loses nothing: the next pose holds everything since
    m.odometry(_odom(0.5, (0.5, 0.0, 0.4)))
    assert m.between(0.5, "e") == pytest.approx(relative((0.2, 0.0, 0.1), (0.5, 0.0, 0.4)))
    assert m.counts == {"odometry": 2}


def test_odometry_that_arrives_after_its_frame_loses_nothing():
    """Messages can overtake one another between processes: a frame handled before its own
    odometry pose takes the nearest one there, and the next frame differences from that
    same pose, so the motions still add up to the whole."""
    m = FrameMotion()
    truth = [(0.1 * i, 0.02 * i * i, 0.1 * i) for i in range(6)]
    moved = []
    for i, pose in enumerate(truth):
        if i != 3:  # frame 3's odometry comes after frame 3
            m.odometry(_odom(0.1 * i, pose))
        d = m.between(0.1 * i, "e")
        if i == 3:
            m.odometry(_odom(0.3, pose))
        if d is not None:
            moved.append(d)
    total = (0.0, 0.0, 0.0)
    for d in moved:
        total = compose(total, d)
    assert len(moved) == 5
    assert total == pytest.approx(relative(truth[0], truth[-1]), abs=1e-12)


def test_without_a_fresh_pose_of_its_own_episode_the_commands_stand():
    m = FrameMotion()
    m.odometry(_odom(0.0, (0.0, 0.0, 0.0)))
    m.between(0.0, "e")
    assert m.between(MAX_AGE_S + 0.01, "e") is None  # the base went quiet
    m.odometry(_odom(1.0, (1.0, 0.0, 0.0)))
    assert m.between(1.0, "e") is None  # its first pose since: nothing to difference
    # the simulator reset the episode (lock-step stamps start again at 0): the last
    # episode's poses at the same stamps are not this one's
    assert m.between(0.0, "f") is None
    m.odometry(_odom(0.0, (5.0, 5.0, 0.0), episode="f"))  # frame 0's, arriving after it
    m.odometry(_odom(0.1, (5.0, 5.0, 1.0), episode="g"))  # another episode's: never f's
    m.odometry(_odom(0.1, (5.1, 5.0, 0.0), episode="f"))
    assert m.between(0.1, "f") == pytest.approx((0.1, 0.0, 0.0))  # from frame 0's late pose
    assert m.counts == {"commands": 2, "odometry": 1}
    off = FrameMotion(use=False)  # IR_*_BASE_ODOMETRY=false: always the commands
    off.odometry(_odom(0.0, (0.0, 0.0, 0.0)))
    off.between(0.0)
    off.odometry(_odom(0.1, (0.1, 0.0, 0.0)))
    assert off.between(0.1) is None and off.counts == {"commands": 1}


def test_an_odometry_message_that_is_not_finite_is_refused():
    with pytest.raises(ValueError, match="must be finite"):
        Odometry(pose=(0.0, float("nan"), 0.0))
