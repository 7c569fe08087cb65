"""The `intent say` grammar and its sequence runner; operator intent helpers."""

from __future__ import annotations

import math

import pytest

from services.planner.intents import operator_intent, robot_angle, select
from services.planner.say import SayError, SayRunner, Step, parse

R90 = math.pi / 2


def test_parse_the_issue_example():
    assert parse("go straight, then turn right at the end") == [Step(0.0), Step(-R90, turn=True)]


@pytest.mark.parametrize(
    ("text", "want"),
    [
        ("Turn left.", [Step(R90, turn=True)]),
        (
            "turn left 30 degrees and then go straight for 2 m",
            [Step(math.radians(30), turn=True), Step(0.0, metres=2.0)],
        ),
        ("bear right; straight for 1.5 s", [Step(-math.pi / 4, turn=True), Step(0.0, seconds=1.5)]),
        ("turn around then keep going", [Step(math.pi, turn=True), Step(0.0)]),
        ("go right for 4 seconds", [Step(-R90, seconds=4.0, turn=True)]),
    ],
)
def test_parse_grammar(text, want):
    assert parse(text) == want


@pytest.mark.parametrize("text", ["", "fly up", "turn sideways", "go straight for ever"])
def test_parse_errors_name_the_words(text):
    with pytest.raises(SayError, match="empty|cannot parse"):
        parse(text)


def test_runner_straight_then_turn_right_is_time_then_turn_triggered():
    run = SayRunner(
        parse("go straight, then turn right"), straight_s=3.0, hold_s=1.0, turn_tol_deg=10
    )
    pose = (0.0, 0.0, 0.5)
    seq = [(t, run.update(t, pose)) for t in (0.0, 1.0, 2.9)]
    assert all(a == pytest.approx(0.0) for _, a in seq)  # hold the start heading
    assert run.update(3.0, pose) == pytest.approx(-R90)  # time up: turn right
    # As the robot turns, the robot-frame intent shrinks toward 0.
    assert run.update(3.5, (0.0, 0.0, 0.5 - 0.6)) == pytest.approx(-R90 + 0.6)
    assert run.index == 1
    turned = (0.0, 0.0, 0.5 - R90 + 0.05)
    assert run.update(4.0, turned) == pytest.approx(-0.05)  # within tolerance: hold
    assert run.update(4.9, turned) == pytest.approx(-0.05)
    assert run.update(5.1, turned) is None and run.done


def test_runner_distance_triggered():
    run = SayRunner(parse("go straight for 2 m, turn left"), hold_s=0.0)
    assert run.update(0.0, (0.0, 0.0, 0.0)) == 0.0
    assert run.update(10.0, (1.9, 0.0, 0.0)) == 0.0  # time does not end a distance step
    assert run.update(11.0, (2.0, 0.1, 0.0)) == pytest.approx(R90)


def test_operator_intent_frames():
    r = operator_intent(90, "robot", ttl_s=2.0)
    assert r.vector == pytest.approx((0.0, 1.0)) and r.angle == pytest.approx(R90)
    w = operator_intent(90, "world")
    assert w.vector is None and w.frame == "world"
    # World heading +y seen from a robot facing +y is straight ahead; facing +x it is left.
    assert robot_angle(w, (0, 0, R90)) == pytest.approx(0.0)
    assert robot_angle(w, (0, 0, 0.0)) == pytest.approx(R90)
    assert robot_angle(r, (0, 0, 1.0)) == pytest.approx(R90)
    with pytest.raises(ValueError, match="frame 'map'"):
        operator_intent(0, "map")
    with pytest.raises(ValueError, match="ttl"):
        operator_intent(0, "robot", ttl_s=0)
    assert select("operator").source == "operator"
    with pytest.raises(ValueError, match="intent source"):
        select("a/b")
