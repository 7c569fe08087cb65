"""Perception, planner, controller and safety co-located in one process (`intentreact up
--colocate`), the simulator in its own: a real-time episode reaches its goal, every service
keeps its own liveliness token and stats, and what one hands to another in memory is not
delivered a second time by Zenoh."""

from __future__ import annotations

import time

import pytest

from evaluation import methods
from evaluation.session import StackSession
from evaluation.stack import StackOptions, imitate_map, service_configs
from services.sim.config import SimServiceConfig
from shared import codec, keys
from shared.launcher import COLOCATED
from shared.messages import ServiceStats, SimReset

SEED = 100001
TOGETHER = ("perception", "planner", "controller", "safety")


@pytest.mark.timeout(400)
def test_colocated_services_drive_an_episode(tmp_path):
    ep, map_path = imitate_map(SEED, tmp_path / "maps")
    cfgs = service_configs(
        methods.get("intentreact"), map_path, ep.goal_object, StackOptions(), lockstep=False
    )
    cfgs["sim"] = SimServiceConfig(
        mode="realtime", scene_version=1, scene_seed=SEED, task="imitate", max_steps=3000
    )
    stats: dict[str, ServiceStats] = {}

    def on_stats(_k: str, payload: bytes) -> None:
        s = codec.decode(payload, ServiceStats)
        stats[s.service] = s

    log = tmp_path / "services.log"
    with StackSession(cfgs, log, startup_timeout_s=120, colocate=TOGETHER) as stack:
        children = set(stack.launcher.status())
        assert COLOCATED in children and not children & set(TOGETHER), children
        stack.subscribe(keys.STATS_ALL, on_stats)
        stack.reset(SimReset(scene_seed=SEED, task="imitate", episode_index=0))
        # the message tells a lost reset (no truth at all) from a robot that drove too slowly
        assert stack.wait_done(240), (
            f"episode did not end: {len(stack.truths)} truths, last {stack.last_truth()}; "
            f"log:\n{log.read_text()[-3000:]}"
        )
        done = stack.last_truth()
        time.sleep(2.5)  # two stats periods after the end: counters settle
        snapshot = dict(stats)
    assert done.success, done
    assert set(TOGETHER) <= set(snapshot), sorted(snapshot)
    perception, planner = snapshot["perception"], snapshot["planner"]
    # the planner reads objects (perception's, in memory) and goals: not twice each object
    assert perception.published > 20
    assert perception.published - 5 <= planner.received <= perception.published + 5, (
        perception.published,
        planner.received,
    )
    assert all(s.rejected == {} for n, s in snapshot.items() if n in TOGETHER), snapshot
