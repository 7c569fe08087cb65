"""Two robots on one router: two full stacks (each with its own simulator) under
IR_ROBOT_ID=r1 and r2, isolated by their key namespaces. An operator intent for r1 switches
r1's controller and never reaches r2's; `intentreact status --fleet` groups the services by
robot."""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import pytest

from evaluation import methods
from evaluation.session import SERVICES, StackSession
from evaluation.stack import StackOptions, imitate_map, service_configs
from services.sim.config import SimServiceConfig
from shared import codec, keys
from shared.messages import SimReset, Waypoints

CLI = [sys.executable, "-c", "from intentreact.cli import main; main()"]
SEEDS = {"r1": 100001, "r2": 100008}


def _configs(seed: int, tmp_path):
    ep, map_path = imitate_map(seed, tmp_path / "maps")
    cfgs = service_configs(
        methods.get("intentreact"), map_path, ep.goal_object, StackOptions(), lockstep=False
    )
    cfgs["sim"] = SimServiceConfig(
        mode="realtime", scene_version=1, scene_seed=seed, max_steps=3000
    )
    return cfgs


class Sources:
    """intent_source of every Waypoints message of one robot, with its arrival time."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.seen: list[tuple[float, str, str]] = []

    def on(self, _key: str, payload: bytes) -> None:
        w = codec.decode(payload, Waypoints)
        with self.lock:
            self.seen.append((time.monotonic(), w.robot_id, w.intent_source))

    def since(self, t0: float) -> list[tuple[str, str]]:
        with self.lock:
            return [(r, s) for t, r, s in self.seen if t > t0]


@pytest.mark.timeout(300)
def test_operator_intent_for_r1_never_moves_r2(tmp_path):
    r1 = StackSession(_configs(SEEDS["r1"], tmp_path), tmp_path / "r1.log", robot_id="r1")
    with r1:
        r2 = StackSession(
            _configs(SEEDS["r2"], tmp_path),
            tmp_path / "r2.log",
            robot_id="r2",
            router_port=r1.port,
        )
        with r2:
            got = {"r1": Sources(), "r2": Sources()}
            r1.subscribe(keys.WAYPOINTS, got["r1"].on)
            r2.subscribe(keys.WAYPOINTS, got["r2"].on)
            time.sleep(0.3)
            for stack, robot in ((r1, "r1"), (r2, "r2")):
                stack.reset(SimReset(scene_seed=SEEDS[robot], task="imitate"))
            t0 = time.monotonic()
            while time.monotonic() - t0 < 30 and not all(g.since(t0) for g in got.values()):
                time.sleep(0.05)
            assert all(g.since(t0) for g in got.values()), "both robots drive"

            status = subprocess.run(
                [*CLI, "status", "--fleet", "--connect", r1.endpoint],
                capture_output=True,
                text=True,
                timeout=60,
            )
            assert status.returncode == 0, status.stderr
            out = status.stdout
            assert "robot r1:" in out and "robot r2:" in out, out
            blocks = out.split("robot r2:")
            for block in blocks:
                assert all(f"  {s}" in block for s in SERVICES), out

            intent = subprocess.run(
                [*CLI, "intent", "set", "--deg", "90", "--ttl", "30", "--select"]
                + ["--connect", r1.endpoint, "--robot-id", "r1"],
                capture_output=True,
                text=True,
                timeout=60,
            )
            assert intent.returncode == 0, intent.stderr
            t1 = time.monotonic()
            time.sleep(3.0)
            r1_after, r2_after = got["r1"].since(t1), got["r2"].since(t1)
    assert r1_after and r2_after, "both robots kept receiving waypoints"
    assert {r for r, _ in r1_after} == {"r1"} and {r for r, _ in r2_after} == {"r2"}
    assert {s for _, s in r1_after} == {"operator"}, r1_after
    assert {s for _, s in r2_after} == {"planner"}, r2_after
