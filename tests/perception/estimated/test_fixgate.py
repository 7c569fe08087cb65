"""The fix gate: a fix near the carried value is taken, one that jumps waits until others
confirm it, and wrong fixes that come alone, disagree or lie too far apart in time never
move the carried value."""

from __future__ import annotations

import math

import pytest

from services.perception.estimated.fixgate import FixGate


def test_a_fix_near_the_carried_value_is_taken_and_a_jump_waits_for_two_more():
    g = FixGate(0.5, 0.3)
    assert g.accept(0, (0.0, 0.0), (0.3, 0.3))  # 0.42 m: a correction
    # the carried value moves with the odometry; the jump keeps its offset (2, 0) from it
    assert not g.accept(1, (0.0, 0.0), (2.0, 0.0))
    assert not g.accept(2, (0.1, 0.0), (2.1, 0.1))
    assert g.accept(3, (0.2, 0.0), (2.2, -0.1))
    assert (g.taken, g.held, g.confirmed) == (2, 2, 1)


def test_jumps_that_disagree_or_are_interrupted_by_a_fix_that_agrees_are_not_taken():
    g = FixGate(0.5, 0.3)
    assert not g.accept(0, (0.0, 0.0), (2.0, 0.0))
    assert not g.accept(1, (0.0, 0.0), (0.0, 2.0))  # another look-alike, elsewhere
    assert not g.accept(2, (0.0, 0.0), (2.0, 0.0))
    assert g.accept(3, (0.0, 0.0), (0.1, 0.0))  # the carried value confirmed: jumps forgotten
    assert not g.accept(4, (0.0, 0.0), (2.0, 0.0))
    assert not g.accept(5, (0.0, 0.0), (2.0, 0.0))  # two held since the agreeing fix
    assert g.confirmed == 0


def test_held_jumps_older_than_the_window_do_not_confirm():
    g = FixGate(0.5, 0.3, confirm=3, window=10)
    assert not g.accept(0, (0.0, 0.0), (2.0, 0.0))
    assert not g.accept(5, (0.0, 0.0), (2.0, 0.0))
    assert not g.accept(12, (0.0, 0.0), (2.0, 0.0))  # frame 0 lies 12 frames back
    assert g.accept(13, (0.0, 0.0), (2.0, 0.0))  # 5, 12, 13
    g.reset()
    assert not g.accept(14, (0.0, 0.0), (2.0, 0.0))  # a new episode holds none


def test_angles_are_compared_wrapped():
    g = FixGate(math.radians(15), math.radians(10), angular=True)
    assert g.accept(0, math.radians(179), math.radians(-179))  # 2 deg apart
    flip = [math.radians(-1) + math.pi, math.radians(3) + math.pi]
    assert not g.accept(1, 0.0, flip[0])
    assert not g.accept(2, 0.0, flip[1])
    assert not g.accept(3, 0.0, math.radians(40))  # 40 deg: disagrees with the flips
    assert g.confirmed == 0


@pytest.mark.parametrize(
    "kw, bad",
    [
        ({"max_jump": 0.0, "agree": 0.3}, "max_jump=0.0"),
        ({"max_jump": 0.5, "agree": 0.3, "confirm": 0}, "confirm=0"),
    ],
)
def test_bad_settings_are_refused_by_name(kw, bad):
    with pytest.raises(ValueError, match=bad):
        FixGate(**kw)
