"""Speed cap by the arc the base will really drive."""

from __future__ import annotations

import pytest

from services.safety.arc_check import limit_speed
from services.safety.synthetic import Box, default_intrinsics, render_depth
from shared.bev import BevBuilder

INTR = default_intrinsics()


def bev_of(boxes):
    return BevBuilder().build(render_depth(boxes, intrinsics=INTR), INTR, 0.4)


def test_free_arc_keeps_speed() -> None:
    assert limit_speed(bev_of([]), 0.5, 0.3, 0.5) == 0.5


def test_wall_ahead_caps_speed_even_when_turning_away() -> None:
    bev = bev_of([Box(0.55, 0.9, -5, 5)])  # grown wall starts ~0.3 m ahead
    v = limit_speed(bev, 0.5, 0.8, 1.0)  # 0.5 m of arc would reach the margin
    assert v < 0.5 and v * 1.0 <= 0.31
    assert limit_speed(bev, 0.5, 0.0, 2.0) == pytest.approx(0.125)  # 0.25 * 0.5 m/s
    assert limit_speed(bev, 0.0, 0.5, 1.0) == 0.0
