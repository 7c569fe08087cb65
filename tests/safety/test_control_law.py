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
