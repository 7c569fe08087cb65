"""Operator tools against the real controller process: `intentreact intent set --deg 90
--select` changes the intent the controller applies on the next frame, and `intent say`
publishes the expected turn-triggered sequence while the robot turns."""

from __future__ import annotations

import math
import subprocess
import sys
import time

import numpy as np

from shared import keys
from shared.messages import Intent, PerceptionObjects, Waypoints
from tests.controller.test_controller_zenoh import _answer, _checkpoint

CLI = [sys.executable, "-c", "from intentreact.cli import main; main()"]


def _cli(cluster, *args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    r = subprocess.run(
        [*CLI, "intent", *args, "--connect", cluster.endpoint, "--robot-id", cluster.robot_id],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert r.returncode == 0, r.stderr
    return r


def test_intent_set_90_deg_switches_the_controller_within_one_frame(cluster, tmp_path):
    ck = tmp_path / "film.pt"
    _checkpoint(ck)
    cluster.start(
        "controller",
        "services.controller",
        {"IR_CONTROLLER_WEIGHTS": str(ck), "IR_CONTROLLER_THREADS": "1"},
    )
    with cluster.bus() as bus:
        chan = bus.channel(keys.WAYPOINTS, Waypoints, size=8)
        before = _answer(bus, chan, 1, timeout=60)
        assert before.intent_source == "planner"
        _cli(cluster, "set", "--deg", "90", "--ttl", "30", "--select")
        after = _answer(bus, chan, 2)  # the first frame after the command returned
        assert (after.intent_source, after.fallback) == ("operator", False)
        np.testing.assert_allclose(after.intent, (0.0, 1.0), atol=1e-9)
        _cli(cluster, "use", "planner")
        assert _answer(bus, chan, 3).intent_source == "planner"


def test_intent_say_turn_then_straight_over_zenoh(cluster):
    with cluster.bus() as bus:
        got = bus.channel(keys.intent("operator"), Intent, size=512)
        say = subprocess.Popen(
            [
                *CLI,
                "intent",
                "say",
                "turn left, then go straight for 1 s",
                "--rate-hz",
                "20",
                "--connect",
                cluster.endpoint,
                "--robot-id",
                cluster.robot_id,
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        yaw, seen, t_end = 0.0, [], time.monotonic() + 40
        while say.poll() is None and time.monotonic() < t_end:
            # the "robot": turns left at 90 deg/s while the intent says to
            if seen and seen[-1] > math.radians(10):
                yaw = min(yaw + math.radians(90) * 0.05, math.pi / 2)
            bus.publish(
                keys.OBJECTS,
                PerceptionObjects(
                    robot_id=bus.robot_id,
                    instances=np.zeros((60, 80), np.int32),
                    instance_ids=[],
                    matched_nodes=[],
                    pose=(0.0, 0.0, yaw),
                ),
            )
            while (m := got.try_recv()) is not None:
                seen.append(m.angle)
            time.sleep(0.05)
        out = say.communicate(timeout=10)[0]
        assert say.returncode == 0, out
        assert "done" in out
    deg = np.degrees(seen)
    assert deg[0] > 80  # first: turn left, 90 deg relative to the start heading
    assert np.all(np.diff(deg[: int(np.argmax(deg < 10))]) <= 1e-6)  # shrinks while turning
    tail = deg[int(np.argmax(deg < 10)) :]
    assert len(tail) >= 10 and np.all(np.abs(tail) < 10)  # then straight (~1 s at 20 Hz)
