"""Control law golden numbers, limits and the no-delay braking rule."""

from __future__ import annotations

import math

import pytest

from services.safety.control_law import Limits, control_law

NO_SMOOTH = Limits(smoothing=1.0)


def test_golden_values_without_smoothing() -> None:
    v, w = control_law((0.3, 0.1), limits=NO_SMOOTH)
    assert v == pytest.approx(0.3)
    assert w == pytest.approx(math.atan2(0.1, 0.3))  # 0.32175 rad/s


def test_clipped_to_limits() -> None:
    v, w = control_law((2.0, 2.0), limits=NO_SMOOTH)
    assert (v, w) == (0.5, pytest.approx(math.pi / 4))
    v, w = control_law((0.1, -3.0), limits=NO_SMOOTH)
    assert w == -1.0 and v == pytest.approx(0.1)


def test_no_reverse_and_turn_in_place() -> None:
    v, w = control_law((-1.0, 0.5), limits=NO_SMOOTH)
    assert v == 0.0 and w == 1.0
    v, w = control_law((1.0, 0.5), limits=NO_SMOOTH, turn_in_place=True)
    assert v == 0.0 and w == pytest.approx(math.atan2(0.5, 1.0))


def test_speed_up_is_smoothed_braking_is_not() -> None:
    lim = Limits(smoothing=0.5)
    v, _ = control_law((2.0, 0.0), (0.0, 0.0), lim)
    assert v == pytest.approx(0.25)  # halfway to v_max
    v, _ = control_law((0.1, 0.0), (0.5, 0.0), lim)
    assert v == pytest.approx(0.1)  # brakes at once
    _, w = control_law((1.0, 1.0), (0.0, 0.0), lim)
    assert w == pytest.approx(0.5 * math.pi / 4)


def test_waypoint_behind_keeps_the_turn_under_way() -> None:
    # A waypoint straight behind whose lateral sign flips every step (what the network
    # gives with the goal behind): the robot must keep turning one way, not rock.
    prev, ws = (0.0, 0.0), []
    for i in range(12):
        dy = 0.1 if i % 2 else -0.1
        prev = control_law((-1.4, dy), prev, Limits())
        ws.append(prev[1])
    assert all(w < 0 for w in ws)  # the first step chose the right-hand turn (dy < 0)
    assert ws[-1] == pytest.approx(-1.0, abs=1e-3)  # and it runs at full rate
    # While driving, within +-behind_deg the bearing's own sign rules, whatever the turn.
    _, w = control_law((-0.2, 1.0), (0.3, -1.0), NO_SMOOTH)
    assert w == 1.0
    # Behind but on the side of the turn already under way: no change.
    _, w = control_law((-1.0, -0.1), (0.0, -0.5), NO_SMOOTH)
    assert w == -1.0


def test_rotating_in_place_does_not_reverse_for_the_other_side() -> None:
    # Rotating left on the spot toward the open direction the safety layer offered; now the
    # controller's own waypoint asks for 91 deg right (it alternated like this for 200
    # steps in scene 100014): keep turning left.
    _, w = control_law((-0.02, -1.34), (0.0, 0.5), NO_SMOOTH)
    assert w == 1.0
    # A small overshoot is corrected the usual way.
    _, w = control_law((1.0, 0.1), (0.0, -0.5), NO_SMOOTH, turn_in_place=True)
    assert w == pytest.approx(math.atan2(0.1, 1.0))
    # reverse_deg sets the limit: rotating left, a waypoint 50 deg to the right keeps the
    # left turn at 45 deg and is corrected at 90.
    _, w = control_law((0.64, -0.77), (0.0, 0.8), NO_SMOOTH, turn_in_place=True)
    assert w == 1.0
    _, w = control_law((0.64, -0.77), (0.0, 0.8), Limits(smoothing=1.0, reverse_deg=90.0), True)
    assert w == pytest.approx(math.atan2(-0.77, 0.64))
    # Once the robot drives, a new turn may go either way.
    _, w = control_law((0.84, 0.55), (0.2, -0.5), NO_SMOOTH, turn_in_place=True)
    assert w == pytest.approx(math.atan2(0.55, 0.84))
