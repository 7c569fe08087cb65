"""An offboard host's clock is off: the planner and the controller run with their clock
shifted by +5 s and by -5 s (every stamp they write and every `now` they read), the other
services and the simulator on the true clock, all as real processes over Zenoh in real time.
The episode still succeeds: freshness is judged on each receiver's own clock."""

from __future__ import annotations

import time

import pytest

from evaluation import methods
from evaluation.session import StackSession
from evaluation.stack import StackOptions, imitate_map, service_configs
from services.sim.config import SimServiceConfig
from shared import codec, keys
from shared.messages import ServiceStats, SimReset

SEED = 100008  # a short imitate episode (about 12 s of robot time)


@pytest.mark.timeout(300)
@pytest.mark.parametrize("offset_s", [5.0, -5.0])
def test_episode_succeeds_with_the_offboard_clock_off(offset_s, tmp_path):
    ep, map_path = imitate_map(SEED, tmp_path / "maps")
    cfgs = service_configs(
        methods.get("intentreact"), map_path, ep.goal_object, StackOptions(), lockstep=False
    )
    for name in ("planner", "controller"):
        cfgs[name] = cfgs[name].model_copy(update={"clock_offset_s": offset_s})
    cfgs["sim"] = SimServiceConfig(
        mode="realtime", scene_version=1, scene_seed=SEED, task="imitate", max_steps=600
    )
    stats: dict[str, ServiceStats] = {}

    def on_stats(_key: str, payload: bytes) -> None:
        s = codec.decode(payload, ServiceStats)
        stats[s.service] = s

    with StackSession(cfgs, tmp_path / "services.log", startup_timeout_s=120) as stack:
        for name in ("planner", "controller", "safety"):
            stack.subscribe(keys.stats(name), on_stats)
        stack.reset(SimReset(scene_seed=SEED, task="imitate", episode_index=0))
        assert stack.wait_done(150), (tmp_path / "services.log").read_text()[-3000:]
        time.sleep(1.2)  # one more stats period
        truth = stack.last_truth()
    assert truth.success, f"offset {offset_s:+} s: {truth}"
    for name in ("planner", "controller", "safety"):
        rejected = stats[name].rejected if name in stats else {}
        assert rejected.get("stale", 0) <= 2, (name, rejected)
