"""The real-robot teach workflow against the real-time simulator (the robot) and the safety
service, every step the operator's command as its own process: scripted teleop drives
through safety while `teach record` keeps a frame every 0.4 m; `map build` makes the map;
`goal set` sends a goal the planner then reports a plan for."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from recording.teach import TeachRun
from shared import keys
from shared.conventions import FIRST_OBJECT_ID
from shared.mapfile import load_map
from shared.messages import CameraFrame, ServiceStats
from shared.procs import wait_until
from shared.traversal import load_traversal


def _cli(cluster, *args: str, module: str = "recording", timeout: float = 60):
    return subprocess.run(
        [sys.executable, "-m", module, *args],
        env={**os.environ, **cluster.env()},
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_teach_run_thins_frames_like_the_simulator():
    from services.sim.traversal import frame_poses

    route = np.stack([np.linspace(0, 3, 61), np.zeros(61), np.zeros(61)], axis=1)
    run = TeachRun()
    for p in route:
        d = np.ones((4, 4), np.float32)
        run.add(
            CameraFrame(
                depth=d, instances=np.zeros((4, 4), np.int32), intrinsics=(1, 1, 2, 2), pose=p
            )
        )
    np.testing.assert_allclose(run.traversal().poses, frame_poses(route))


def test_a_frame_without_truth_is_refused_with_the_fix():
    run = TeachRun()
    bare = CameraFrame(depth=np.ones((4, 4), np.float32), intrinsics=(1, 1, 2, 2))
    with pytest.raises(ValueError, match="IR_SIM_SEND_TRUTH=true"):
        run.add(bare)
    assert run.frames == [] and run.seen == 1


def test_teleop_teach_map_goal_against_the_realtime_sim(cluster, tmp_path):
    cluster.start("sim", "services.sim", {"IR_SIM_MODE": "realtime", "IR_SIM_SCENE_SEED": "100001"})
    cluster.start("safety", "services.safety")
    cluster.start("planner", "services.planner")
    trav = tmp_path / "traversal.npz"
    with cluster.bus() as bus:
        wait_until(lambda: len(bus.alive(keys.HEALTH_ALL)) == 3, 60, "sim, safety, planner")
        teach = subprocess.Popen(
            [sys.executable, "-m", "recording", "teach", "record", "-o", str(trav)],
            env={**os.environ, **cluster.env()},
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        assert "teach: recording" in teach.stdout.readline()
        drive = _cli(cluster, "teleop", "--script", "w w w w w:3 a:1 d d:1.5 x:0.3 q")
        assert drive.returncode == 0, drive.stdout + drive.stderr
        teach.send_signal(signal.SIGTERM)
        out, _ = teach.communicate(timeout=30)
        assert teach.returncode == 0, out
        tr = load_traversal(trav)
        steps = np.hypot(*np.diff(tr.poses[:, :2], axis=0).T)
        assert len(tr.poses) >= 4, out  # ~1.5 m or more driven at up to 0.5 m/s
        assert np.all(steps[:-1] >= 0.4 - 0.06) and np.all(steps < 0.4 + 0.1), steps
        assert tr.rgb.shape[1:] == (240, 320, 3) and tr.camera_height == 0.4

        map_path = tmp_path / "map.irmap"
        built = _cli(
            cluster, "map", "build", str(trav), "-o", str(map_path), module="intentreact.cli"
        )
        assert built.returncode == 0, built.stdout + built.stderr
        topo = load_map(map_path)
        objects = sorted({int(i) for i in topo.node_instance if i >= FIRST_OBJECT_ID})
        assert objects, "the teach run saw no object"

        stats = bus.channel(keys.stats("planner"), ServiceStats, size=8)
        robot = ["--robot-id", cluster.robot_id, "--connect", cluster.endpoint]
        bad = _cli(
            cluster,
            "goal",
            "set",
            "--category",
            "chair",
            "--map",
            str(map_path),
            *robot,
            module="intentreact.cli",
        )
        assert bad.returncode != 0 and "records no object categories" in bad.stderr, bad.stderr
        goal = _cli(
            cluster,
            "goal",
            "set",
            "--object",
            str(objects[0]),
            "--map",
            str(map_path),
            *robot,
            module="intentreact.cli",
        )
        assert goal.returncode == 0, goal.stdout + goal.stderr

        def planned():
            s = stats.recv(0.2)
            return (
                s
                if s is not None and s.extra.get("plan") and s.extra["goal"] == objects[0]
                else None
            )

        s = wait_until(planned, 15, "the planner's plan")
        assert s.extra["map"] == str(map_path.resolve()) and s.extra["reachable_nodes"] > 0
        assert s.extra["error"] == "", json.dumps(s.extra)


def test_teleop_keys_and_script():
    import pytest

    from recording.teleop import ScriptError, TeleopState, drive, parse_script, scripted_keys

    assert parse_script("w w:1.5 space x q") == [
        ("w", 0.0),
        ("w", 1.5),
        (" ", 0.0),
        ("x", 0.0),
        ("q", 0.0),
    ]
    with pytest.raises(ScriptError, match="key must be"):
        parse_script("z")
    s = TeleopState()
    for ch in "wwwwwwwaaaaaa":
        s.key(ch)
    assert (s.v, s.w) == (0.5, 1.0)  # capped
    sent: list[tuple[float, float]] = []
    end = drive(lambda v, w: sent.append((v, w)), scripted_keys(parse_script("w a:0.2")), 50.0)
    assert end.quit and sent[-1] == (0.0, 0.0) and (0.1, 0.25) in sent  # ends stopped
