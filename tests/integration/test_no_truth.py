"""A simulator that sends no truth: its camera frames carry RGB and depth only, as a real
robot's. Estimated perception (segmenter, VLAD-PR, RootSIFT association, essential-matrix
yaw), the planner, the controller and a safety layer on odometry still drive the robot
through a real router; the truth stays on sim/truth, read here only to judge. The world runs
in lock-step (it waits for each command) with the benchmark's settings, so the distributed
stack must retrace the in-process episode exactly and reach its goal; in real time a slower
machine carries the yaw over longer gaps between estimates. (This test once stepped the world
by 0.1 s a command, not the benchmark's 0.25 s, and its robot did not reach a goal the
benchmark's reaches in 122 steps.)"""

from __future__ import annotations

import time

import numpy as np
import pytest

from evaluation import methods
from evaluation.distributed import episode_configs
from evaluation.episode import run_episode, sim_logic_for
from evaluation.estimated_map import estimated_map_for
from evaluation.experiments import Job
from evaluation.session import StackSession
from evaluation.stack import StackOptions, build_stack
from services.perception.config import PerceptionConfig
from services.perception.estimated.segmentation import Segmenter
from services.sim.episodes import make_episodes
from services.sim.geodesic import Geodesic
from services.sim.scene import generate_scene
from services.sim.world import Simulator
from shared import codec, keys
from shared.messages import CameraFrame, PerceptionObjects, ServiceStats, SimReset

# a validation scene; its Imitate episode reaches the goal in lock-step with either localiser
# (its Shortcut episode, used before, did only while robot frames had a light of their own)
SEED, TASK, MAX_STEPS = 900, "imitate", 300


def _world(tmp_path):
    """The scene's simulator and geodesic expert, the stack's options (estimated perception,
    VLAD-PR), the episode and its estimated map with the goal object; close the simulator."""
    scene = generate_scene(SEED, 2)
    sim, geo = Simulator(scene), Geodesic(scene)
    opts = StackOptions(
        structure_ids=tuple(scene.structure_ids),
        scene_version=2,
        perception="estimated",
        place="vlad",
    )
    ep = make_episodes(SEED, TASK, 1, geodesic=geo)[0]
    seg = Segmenter(PerceptionConfig().segmenter)
    map_path, goal = estimated_map_for(ep, sim, tmp_path / "maps", seg)
    return sim, geo, opts, ep, map_path, goal


def _collect_stats(stack: StackSession, stats: dict[str, ServiceStats]) -> None:
    """Keep each service's latest stats in `stats` while the session runs."""

    def on_stats(_k: str, payload: bytes) -> None:
        s = codec.decode(payload, ServiceStats)
        stats[s.service] = s

    stack.subscribe(keys.STATS_ALL, on_stats)


@pytest.mark.timeout(400)
def test_estimated_perception_drives_without_truth(tmp_path):
    method = methods.get("intentreact")
    sim, geo, opts, ep, map_path, goal = _world(tmp_path)
    try:
        assert goal > 0
        # the same episode in-process: the distributed stack must retrace it step for step
        inproc = run_episode(
            ep,
            build_stack(method, map_path, goal, opts),
            sim_logic_for(sim, geo, MAX_STEPS, rgb=True, truth=False),
            method.name,
            record=True,
        )
    finally:
        sim.close()
    cfgs = episode_configs(
        Job("main", method.name, SEED, TASK), map_path, goal, opts, MAX_STEPS, scene_version=2
    )
    assert cfgs["safety"].pose_source == "odometry"
    assert not cfgs["sim"].send_truth and cfgs["sim"].send_rgb
    frames: list[CameraFrame] = []
    objects: list[PerceptionObjects] = []
    stats: dict[str, ServiceStats] = {}

    def on_frame(_k: str, payload: bytes) -> None:
        if len(frames) < 5:
            frames.append(codec.decode(payload, CameraFrame))

    def on_objects(_k: str, payload: bytes) -> None:
        objects.append(codec.decode(payload, PerceptionObjects))

    log = tmp_path / "services.log"
    with StackSession(cfgs, log, startup_timeout_s=120) as stack:
        stack.subscribe(keys.FRAME, on_frame)
        stack.subscribe(keys.OBJECTS, on_objects)
        _collect_stats(stack, stats)
        stack.reset(SimReset(scene_seed=SEED, task=TASK, episode_index=0))
        ended = stack.wait_done(300)
        done = stack.last_truth()
        truths = dict(stack.truths)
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
    assert matched >= 0.7 * len(objects)  # measured 0.84 (103 of 123)
    # it drives, to the goal, along exactly the in-process trajectory (in lock-step nothing
    # may depend on which message reaches a process first)
    assert done.success and inproc.success, (ended, done, inproc.steps)
    poses = np.array([truths[k].pose for k in sorted(truths)][:-1])
    np.testing.assert_array_equal(poses, np.array([r.pose for r in inproc.trajectory]))


@pytest.mark.timeout(400)
def test_the_bases_odometry_crosses_the_router_and_carries_the_pose(tmp_path):
    """A simulated base 15 % off its commands that publishes its odometry (2 % off) on
    base/odom: through a real router, perception and safety carry their poses by it (their
    stats say so) and the robot drives. Between processes a frame can overtake its own
    odometry pose (then it takes the one before, and the next frame catches up), so unlike the
    test above the distributed run is not held to retrace the in-process one step for step."""
    steps, base_error, odometry = 40, 0.15, 0.02
    method = methods.get("intentreact")
    sim, _geo, opts, _ep, map_path, goal = _world(tmp_path)
    sim.close()
    job = Job("main", method.name, SEED, TASK)
    cfgs = episode_configs(job, map_path, goal, opts, steps, 2, base_error, odometry)
    stats: dict[str, ServiceStats] = {}
    log = tmp_path / "services.log"
    with StackSession(cfgs, log, startup_timeout_s=120) as session:
        _collect_stats(session, stats)
        session.reset(SimReset(scene_seed=SEED, task=TASK, episode_index=0))
        assert session.wait_done(300), log.read_text()[-3000:]
        done = session.last_truth()
        time.sleep(2.5)  # two stats periods: the counters settle
    for name in ("perception", "safety"):
        assert stats[name].rejected == {}, (name, stats[name].rejected)
        # steps + 1 frames (the last one, done, too), all but the first moved by a motion
        moved = stats[name].extra["motion_from"]
        assert sum(moved.values()) == steps and moved.get("odometry", 0) >= 0.9 * steps, moved
    assert done.travelled > 1.0, done
