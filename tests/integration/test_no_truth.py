"""A simulator that sends no truth: its camera frames carry RGB and depth only, as a real
robot's. Estimated perception (segmenter, VLAD-PR, RootSIFT association, essential-matrix
yaw), the planner, the controller and a safety layer on odometry still drive the robot
through a real router; the truth stays on sim/truth, read here only to judge. The world runs
in lock-step (it waits for each command), so where the robot ends does not depend on how fast
this machine is: in real time a slower machine carries the yaw over longer gaps between
estimates, and the same episode once ended 1 m short of the progress asserted here."""

from __future__ import annotations

import time

import pytest

from evaluation import methods
from evaluation.estimated_map import estimated_map_for
from evaluation.session import StackSession
from evaluation.stack import StackOptions, service_configs
from services.perception.config import PerceptionConfig
from services.perception.estimated.segmentation import Segmenter
from services.sim.config import SimServiceConfig
from services.sim.episodes import make_episodes
from services.sim.geodesic import Geodesic
from services.sim.scene import generate_scene
from services.sim.world import Simulator
from shared import codec, keys
from shared.messages import CameraFrame, PerceptionObjects, ServiceStats, SimReset

# a validation scene; its Imitate episode reached the goal in lock-step with either localiser
# (its Shortcut episode, used before, did only while robot frames had a light of their own)
SEED, TASK = 900, "imitate"


@pytest.mark.timeout(400)
def test_estimated_perception_drives_without_truth(tmp_path):
    scene = generate_scene(SEED, 2)
    sim = Simulator(scene)
    try:
        ep = make_episodes(SEED, TASK, 1, geodesic=Geodesic(scene))[0]
        map_path, goal = estimated_map_for(
            ep, sim, tmp_path / "maps", Segmenter(PerceptionConfig().segmenter)
        )
    finally:
        sim.close()
    assert goal > 0
    opts = StackOptions(scene_version=2, perception="estimated", place="vlad")
    cfgs = service_configs(methods.get("intentreact"), map_path, goal, opts, lockstep=True)
    assert cfgs["safety"].pose_source == "odometry"
    cfgs["sim"] = SimServiceConfig(
        mode="lockstep",
        scene_seed=SEED,
        scene_version=2,
        task=TASK,
        max_steps=900,
        send_truth=False,
    )
    frames: list[CameraFrame] = []
    objects: list[PerceptionObjects] = []
    stats: dict[str, ServiceStats] = {}

    def on_frame(_k: str, payload: bytes) -> None:
        if len(frames) < 5:
            frames.append(codec.decode(payload, CameraFrame))

    def on_objects(_k: str, payload: bytes) -> None:
        objects.append(codec.decode(payload, PerceptionObjects))

    def on_stats(_k: str, payload: bytes) -> None:
        s = codec.decode(payload, ServiceStats)
        stats[s.service] = s

    log = tmp_path / "services.log"
    with StackSession(cfgs, log, startup_timeout_s=120) as stack:
        stack.subscribe(keys.FRAME, on_frame)
        stack.subscribe(keys.OBJECTS, on_objects)
        stack.subscribe(keys.STATS_ALL, on_stats)
        stack.reset(SimReset(scene_seed=SEED, task=TASK, episode_index=0))
        ended = stack.wait_done(300)
        done = stack.last_truth()
        time.sleep(2.5)  # two stats periods: the counters settle
    tail = log.read_text()[-3000:]
    assert done is not None, tail
    # the camera sent no ids and no pose, and nothing downstream refused its frames
    assert frames and all(
        f.instances is None and f.pose is None and f.rgb is not None for f in frames
    )
    for name in ("perception", "planner", "controller", "safety"):
        assert stats[name].rejected == {}, (name, stats[name].rejected, tail)
    localised = [o for o in objects if o.localized_image >= 0]
    assert len(localised) >= 0.9 * len(objects) > 20, (len(localised), len(objects))
    matched = sum(1 for o in objects if any(o.matched_nodes))
    print(f"objects {len(objects)}, localised {len(localised)}, with a match {matched}; {done}")
    assert matched >= 0.1 * len(objects)  # measured 0.24 (212 of 902)
    # it drives: metres travelled and the distance to the goal shrinks (or the goal reached)
    assert done.travelled > 2.0, done
    assert done.success or done.geodesic_to_goal < done.initial_distance - 1.0, (ended, done)
