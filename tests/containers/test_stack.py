"""The compose stack in containers (podman, no registry; scripts/containers.sh builds the images):
every service's liveliness token on the published router port, a kill -9 of the controller
container's main process that the restart policy survives while the robot holds still, one
real-time episode to its end, and nothing left running."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from shared import keys
from shared.bus import Bus, BusSettings
from shared.launcher import COMPOSE
from shared.messages import SimReset
from shared.procs import wait_until
from tests.integration.support import Truths

REPO = COMPOSE.parent
SCRIPT = REPO / "scripts" / "containers.sh"
LOCAL = REPO / "containers" / "compose.local.yml"
SEED = 100001  # a version-2 imitate episode of 6.3 m
SERVICES = {"perception", "planner", "controller", "safety", "sim"}
ROUTER = "tcp/127.0.0.1:7447"


def _why_not() -> str | None:
    if os.environ.get("IR_CONTAINER_TEST") != "1":
        return "the container stage builds ~4.5 GB of images: CI runs it (IR_CONTAINER_TEST=1)"
    if os.geteuid() != 0:
        return "rootful podman needs root"
    if shutil.which("podman") is None and shutil.which("apt-get") is None:
        return "no podman, and no apt-get to install it"
    return None


def sh(*args: str, timeout: float = 120) -> str:
    r = subprocess.run(
        [str(SCRIPT), *args], capture_output=True, text=True, timeout=timeout, cwd=REPO
    )
    assert r.returncode == 0, f"containers.sh {' '.join(args)}:\n{r.stdout}\n{r.stderr}"
    return r.stdout


def test_local_images_cover_the_compose_services():
    main = yaml.safe_load(COMPOSE.read_text())["services"]
    local = yaml.safe_load(LOCAL.read_text())["services"]
    assert set(local) == set(main)
    version = main["router"]["image"].split(":")[1]
    assert local["router"]["image"] == f"localhost/intentreact-router:{version}"
    for name in ("perception", "safety"):  # neither torch nor MuJoCo
        assert local[name]["image"].startswith("localhost/intentreact-runtime:"), name


def _wait(pred, timeout: float, what: str):
    try:
        return wait_until(pred, timeout, what, step=0.05)
    except TimeoutError as e:
        logs = sh("compose", "logs", "--tail", "20", timeout=60)
        raise AssertionError(f"{e}; logs:\n{logs[-6000:]}") from e


def _pid(service: str) -> int:
    return int(sh("podman", "inspect", "-f", "{{.State.Pid}}", f"intentreact_{service}_1"))


def _alive(bus: Bus) -> set[str]:
    return {s.split("/", 1)[1] for s in bus.alive(keys.HEALTH_ALL)}


def _back(bus: Bus, service: str, timeout: float) -> float:
    """When a query last began that found `service`'s token missing (one takes up to 1 s)."""
    deadline = time.monotonic() + timeout
    missing = time.time()
    while time.monotonic() < deadline:
        t_query = time.time()
        if service in _alive(bus):
            return missing
        missing = t_query
        time.sleep(0.05)
    raise AssertionError(f"{service} not back within {timeout} s")


def _test_files(tmp_path: Path) -> Path:
    """The episode's map in a data folder for the containers, and the overrides that use it:
    the compose stack's own defaults, version-2 scenes and the weights trained on them."""
    from evaluation.stack import imitate_map

    ep, map_path = imitate_map(SEED, tmp_path / "maps", version=2)
    data = tmp_path / "data"
    data.mkdir()
    shutil.copy(map_path, data / "map.irmap")
    mount = {"volumes": [f"{data}:/app/data"]}
    doc = {
        "services": {
            "perception": mount,
            "planner": {**mount, "environment": {"IR_PLANNER_GOAL_OBJECT": str(ep.goal_object)}},
            "sim": {"environment": {"IR_SIM_SCENE_SEED": str(SEED), "IR_SIM_MAX_STEPS": "600"}},
        }
    }
    path = tmp_path / "compose.test.yml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.skipif(_why_not() is not None, reason=str(_why_not()))
@pytest.mark.timeout(1500)
def test_compose_stack_in_containers(tmp_path):
    with socket.socket() as s:
        assert s.connect_ex(("127.0.0.1", 7447)) != 0, "port 7447 is taken: the router needs it"
    t_start = time.monotonic()
    print(sh("build", "router", "runtime", "controller", "sim", timeout=1200))
    t_built = time.monotonic()
    override = _test_files(tmp_path)
    truths = Truths()
    try:
        sh("compose", "-f", str(override), "--profile", "sim", "up", "-d", "--no-build")
        with Bus(BusSettings(connect=[ROUTER], robot_id="robot0", connect_timeout_ms=30000)) as bus:
            _wait(lambda: _alive(bus) >= SERVICES, 300, f"the tokens of {sorted(SERVICES)}")
            t_up = time.monotonic()
            status = subprocess.run(
                [sys.executable, "-m", "intentreact.cli", "status", "--connect", ROUTER],
                capture_output=True,
                text=True,
                timeout=60,
            ).stdout
            for name in SERVICES:
                assert any(line.split()[:2] == [name, "alive"] for line in status.splitlines()), (
                    status
                )
            bus.subscribe(keys.SIM_TRUTH, truths.on)
            time.sleep(0.5)
            bus.publish(keys.SIM_RESET, SimReset(scene_seed=SEED, task="imitate"))
            t_reset = time.time()
            _wait(lambda: any(abs(t.v) > 0.05 for t in truths.after(t_reset)), 120, "driving")
            pid = _pid("controller")
            t_kill = time.time()
            os.kill(pid, signal.SIGKILL)
            stopped = _wait(
                lambda: next((t for t in truths.after(t_kill) if t.v == 0 and t.w == 0), None),
                10,
                "the base stopped after kill -9 of the controller",
            )
            _wait(lambda: "controller" not in _alive(bus), 10, "the controller's token gone")
            t_back = _back(bus, "controller", 120)
            assert _pid("controller") != pid
            gone = [t for t in truths.after(stopped.stamp) if t.stamp < t_back]
            moved = [(round(t.stamp - t_kill, 2), t.v, t.w) for t in gone if t.v or t.w]
            assert gone and not moved, f"moved while the controller was gone: {moved}"
            done = _wait(
                lambda: next((t for t in truths.after(t_reset) if t.done), None),
                300,
                "the episode to end",
            )
        print(
            f"built in {t_built - t_start:.0f} s, all tokens {t_up - t_built:.0f} s after up; "
            f"base stopped {stopped.stamp - t_kill:.3f} s after the kill, controller back after "
            f"{t_back - t_kill:.1f} s; episode done after {done.stamp - t_reset:.1f} s, "
            f"success={done.success}"
        )
    finally:
        sh("down", timeout=180)
    left = sh("podman", "ps", "-aq", "--filter", "label=com.docker.compose.project=intentreact")
    assert left == "", f"containers left: {left}"
