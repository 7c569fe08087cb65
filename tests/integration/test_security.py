"""Authentication and access control on a real router: sessions without valid credentials
are refused; a privileged key reaches its subscribers only from its role (safety/cmd from
safety, intent selection from an operator), checked with a positive control each time."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from shared import keys
from shared.messages import VelocityCommand, Waypoints
from tests.controller.test_controller_zenoh import _answer, _checkpoint

CLI = [sys.executable, "-c", "from intentreact.cli import main; main()"]


def test_sessions_without_valid_credentials_are_refused(secure_cluster):
    from shared.bus import Bus, BusSettings

    base = {"connect": [secure_cluster.endpoint], "connect_timeout_ms": 1500}
    with pytest.raises(Exception):  # noqa: B017 - zenoh's ZError
        Bus(BusSettings(**base))
    with pytest.raises(Exception):  # noqa: B017
        Bus(BusSettings(**base, user="safety", password="not-the-password"))
    with pytest.raises(Exception):  # noqa: B017
        Bus(BusSettings(**base, user="intruder", password="whatever"))
    with secure_cluster.bus("safety") as bus:  # the real password opens a session
        assert bus.session.zid()


def _cmd(robot_id: str, v: float) -> VelocityCommand:
    return VelocityCommand(robot_id=robot_id, stamp=time.time(), v=v, w=0.0)


def test_only_safety_commands_reach_the_simulator(secure_cluster):
    got: list[float] = []
    with (
        secure_cluster.bus("sim") as sim,
        secure_cluster.bus("controller") as controller,
        secure_cluster.bus("operator") as operator,
        secure_cluster.bus("safety") as safety,
    ):
        from shared import codec

        sub = sim.subscribe(keys.CMD, lambda _k, p: got.append(codec.decode(p).v))
        time.sleep(0.5)
        deadline = time.monotonic() + 10
        while 0.3 not in got and time.monotonic() < deadline:  # until the route exists
            controller.publish(keys.CMD, _cmd(secure_cluster.robot_id, 0.1))
            operator.publish(keys.CMD, _cmd(secure_cluster.robot_id, 0.2))
            safety.publish(keys.CMD, _cmd(secure_cluster.robot_id, 0.3))
            time.sleep(0.05)
        for _ in range(20):
            controller.publish(keys.CMD, _cmd(secure_cluster.robot_id, 0.1))
            operator.publish(keys.CMD, _cmd(secure_cluster.robot_id, 0.2))
        safety.publish(keys.CMD, _cmd(secure_cluster.robot_id, 0.3))
        time.sleep(0.5)
        sub.undeclare()
    assert 0.3 in got, "safety's command never arrived: the positive control failed"
    assert set(got) == {0.3}, f"unprivileged commands reached the simulator: {sorted(set(got))}"


def _cli_as(cluster, user: str, *args: str) -> subprocess.CompletedProcess:
    env = {**cluster.identity(user), "PATH": "/usr/bin:/bin"}
    return subprocess.run(
        [*CLI, "intent", *args, "--connect", cluster.endpoint, "--robot-id", cluster.robot_id],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )


def test_only_an_operator_switches_the_intent_source(secure_cluster, tmp_path):
    ck = tmp_path / "film.pt"
    _checkpoint(ck)
    secure_cluster.start(
        "controller",
        "services.controller",
        {"IR_CONTROLLER_WEIGHTS": str(ck), "IR_CONTROLLER_THREADS": "1"},
    )
    with secure_cluster.bus("planner") as bus:
        chan = bus.channel(keys.WAYPOINTS, Waypoints, size=8)
        assert _answer(bus, chan, 1, timeout=60).intent_source == "planner"
        r = _cli_as(secure_cluster, "viz", "use", "none")  # authenticated, not an operator
        assert r.returncode == 0, r.stderr
        time.sleep(0.5)
        assert _answer(bus, chan, 2).intent_source == "planner"
        r = _cli_as(secure_cluster, "operator", "use", "none")
        assert r.returncode == 0, r.stderr
        time.sleep(0.5)
        assert _answer(bus, chan, 3).intent_source == "none"
        r = _cli_as(secure_cluster, "nobody-here", "use", "planner")
        assert r.returncode != 0 and "IR_PASSWORD_FILE" in r.stderr + r.stdout
