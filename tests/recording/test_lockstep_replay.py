"""The recording is the mock camera: a lock-step episode of the full stack (router + four
services + lock-step simulator, each its own process) is recorded; then only its camera
frames are replayed, with no simulator, into fresh perception, planner, controller and
safety processes under another robot id. They answer every frame with the recorded
command, field for field and bit for bit."""

from __future__ import annotations

import os
import time

from evaluation.distributed import episode_configs
from evaluation.experiments import Job
from evaluation.session import StackSession
from evaluation.stack import StackOptions, imitate_map
from recording.record import Recorder
from recording.replay import read, replay
from shared import codec, keys
from shared.messages import SimReset, VelocityCommand
from shared.procs import wait_until
from shared.service import config_env

SEED, STEPS = 100003, 15
STACK = ("perception", "planner", "controller", "safety")


def _commands(payloads) -> dict[int, tuple]:
    """seq -> the command's decided fields (stops before the first waypoints carry seq 0
    and the wall clock: left out)."""
    out = {}
    for p in payloads:
        c = codec.decode(p, VelocityCommand)
        if c.seq == 0:
            continue
        assert c.seq not in out, f"two commands for frame {c.seq}"
        out[c.seq] = (
            c.v,
            c.w,
            c.refined_waypoint,
            c.raw_waypoint,
            c.refined,
            c.stopped,
            c.reason,
            None if c.bev is None else c.bev.tobytes(),
        )
    return out


def test_replayed_camera_frames_reproduce_the_recorded_commands(cluster, tmp_path):
    ep, map_path = imitate_map(SEED, tmp_path / "maps")
    cfgs = episode_configs(
        Job("main", "intentreact", SEED, "imitate"), map_path, ep.goal_object, StackOptions(), STEPS
    )
    path = tmp_path / "episode.mcap"
    with StackSession(cfgs, tmp_path / "stack.log") as stack:
        recorder = Recorder(stack.bus, path).start()
        seen: set[int] = set()
        stack.subscribe(keys.CMD, lambda _k, p: seen.add(codec.decode(p).seq))
        time.sleep(0.3)  # the subscriptions reach the router
        stack.reset(SimReset(scene_seed=SEED, task="imitate", episode_index=0))
        assert stack.wait_done(60), (tmp_path / "stack.log").read_text()[-3000:]
        # the last frame is answered too (the simulator then rejects it: episode done)
        last = stack.last_truth().seq
        wait_until(lambda: last in seen, 10, "the last frame's command")
        time.sleep(0.1)
        recorder.stop()
    recorded = _commands(m.payload for m in read(path, [keys.CMD]))
    frames = [m for m in read(path, [keys.FRAME])]
    assert len(frames) == STEPS + 1 and len(recorded) == STEPS + 1, (len(frames), len(recorded))
    assert any(abs(v[0]) > 0 for v in recorded.values()), "the robot never drove"

    # the same stack, fresh processes, another robot id, no simulator
    for name in STACK:
        cluster.start(name, f"services.{name}", config_env(cfgs[name]))
    got: list[bytes] = []
    with cluster.bus() as bus:
        wait_until(lambda: len(bus.alive(keys.HEALTH_ALL)) == len(STACK), 60, "the four services")
        sub = bus.subscribe(keys.CMD, lambda _k, p: got.append(p))
        stats = replay(bus, path, rate=1.0, patterns=[keys.FRAME], step_on=keys.CMD)
        time.sleep(0.2)
        sub.undeclare()
    assert dict(stats.published) == {keys.FRAME: STEPS + 1} and stats.step_timeouts == 0
    assert os.environ.get("IR_ROBOT_ID") != cluster.robot_id
    assert {codec.decode(p).robot_id for p in got} == {cluster.robot_id}
    replayed = _commands(got)
    assert replayed.keys() == recorded.keys()
    for seq in sorted(recorded):
        assert replayed[seq] == recorded[seq], f"frame {seq}"
