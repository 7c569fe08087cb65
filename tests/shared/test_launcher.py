"""`intentreact up` supervises like compose: a killed service comes back with backoff while
the others keep running, `status` shows restarts and the last exit code, Ctrl-C stops all."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from shared import keys
from shared.bus import Bus, BusSettings
from shared.launcher import BACKOFF_MAX_S, BACKOFF_START_S, Launcher
from shared.messages import ServiceStats
from shared.procs import REPO, Proc, free_port, wait_until

COMPOSE = """
services:
  router:
    image: eclipse/zenoh:1.10.2
  echo_a:
    command: ["python", "-m", "tests.shared.echo_service"]
    environment: {IR_ECHO_NAME: echo_a}
  echo_b:
    command: ["python", "-m", "tests.shared.echo_service"]
    environment: {IR_ECHO_NAME: echo_b}
"""


def _children(bus: Bus) -> dict:
    chan = bus.channel(keys.stats("launcher"), ServiceStats, size=4)
    msg = chan.recv(3.0)
    chan.close()
    return msg.extra if msg else {}


@pytest.mark.timeout(120)
def test_killed_service_restarts_others_keep_running(tmp_path):
    compose = tmp_path / "compose.yml"
    compose.write_text(COMPOSE)
    port = free_port()
    robot = f"t{os.getpid()}"
    up = Proc(
        "up",
        [
            sys.executable,
            "-m",
            "intentreact.cli",
            "up",
            "--port",
            str(port),
            "--no-sim",
            "--compose",
            str(compose),
        ],
        {"IR_ROBOT_ID": robot},
    )
    try:
        settings = BusSettings(
            connect=[f"tcp/127.0.0.1:{port}"], robot_id=robot, connect_timeout_ms=20000
        )
        with Bus(settings) as bus:
            wait_until(
                lambda: (
                    {"echo_a", "echo_b"} <= {s.split("/")[1] for s in bus.alive(keys.HEALTH_ALL)}
                ),
                30,
                "both services alive",
            )
            before = wait_until(
                lambda: _children(bus).get("echo_a", {}).get("pid") and _children(bus),
                10,
                "launcher stats",
            )
            os.kill(before["echo_a"]["pid"], signal.SIGKILL)
            t0 = time.monotonic()

            def back():
                c = _children(bus)
                a = c.get("echo_a", {})
                return c if a.get("alive") and a.get("pid") != before["echo_a"]["pid"] else None

            after = wait_until(back, 10, "echo_a restarted")
            wait_until(
                lambda: "echo_a" in {s.split("/")[1] for s in bus.alive(keys.HEALTH_ALL)},
                10,
                "echo_a token back",
            )
            assert time.monotonic() - t0 < 5.0 + 1.0  # backoff 1 s + start-up
            assert after["echo_a"]["restarts"] == 1 and after["echo_a"]["last_exit"] == -9
            assert (
                after["echo_b"]["pid"] == before["echo_b"]["pid"]
                and after["echo_b"]["restarts"] == 0
            )
        out = subprocess.run(
            [
                sys.executable,
                "-m",
                "intentreact.cli",
                "status",
                "--connect",
                f"tcp/127.0.0.1:{port}",
                "--robot-id",
                robot,
                "--wait-s",
                "2.5",
            ],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=60,
        ).stdout
        line = next(ln for ln in out.splitlines() if ln.startswith("echo_a"))
        assert "alive" in line and "restarts=1 last_exit=-9" in line, out
        up.signal(signal.SIGINT)
        up.p.wait(15)
        assert up.p.returncode == 0, up.log()
        for c in after.values():
            with pytest.raises(ProcessLookupError):
                os.kill(c["pid"], 0)
    finally:
        up.stop()


def test_backoff_doubles_to_its_cap(tmp_path):
    compose = tmp_path / "compose.yml"
    compose.write_text(COMPOSE)
    launcher = Launcher(
        port=free_port(), compose=compose, with_router=False, log_path=tmp_path / "l.log"
    )
    launcher.start()
    try:
        child = next(c for c in launcher.children if c.name == "echo_a")
        waits = []
        now = 0.0
        for _ in range(7):
            child.proc.kill()
            child.proc.wait()
            child.started_at = now  # failed at once: no stable period
            launcher.supervise(now)
            waits.append(child.restart_at - now)
            now = child.restart_at
            launcher.supervise(now)  # runs the restart
        assert waits == [min(BACKOFF_START_S * 2**i, BACKOFF_MAX_S) for i in range(7)]
        assert child.restarts == 7
    finally:
        launcher.stop()
