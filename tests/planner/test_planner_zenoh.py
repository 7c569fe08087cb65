"""Perception + planner as real processes over Zenoh: guidance and intents flow; a goal not
in the map is named in the log and answered with safe guidance; the service stays up and
recovers; operator CLI commands reach the bus."""

from __future__ import annotations

import math
import time

import numpy as np
from typer.testing import CliRunner

from services.planner.builder import build_map
from services.planner.cli import intent_app
from services.planner.synthetic import corridor_traversal, render
from shared import keys
from shared.mapfile import save_map
from shared.messages import CameraFrame, Goal, Guidance, Intent, IntentSelect
from shared.procs import wait_until

GOAL = 21


def _frame(teach, robot_id: str, seq: int) -> CameraFrame:
    pose = teach.poses[2]
    inst, depth = render(teach.objects, pose, teach.intrinsics, 0.4)
    return CameraFrame(
        robot_id=robot_id,
        seq=seq,
        depth=depth,
        instances=inst,
        intrinsics=tuple(teach.intrinsics),
        pose=tuple(pose),
    )


def _next_guidance(bus, chan, teach, seq, want, timeout=15.0) -> Guidance:
    """Publish frames until a guidance for a frame sent now satisfies `want`."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        seq += 1
        bus.publish(keys.FRAME, _frame(teach, bus.robot_id, seq))
        g = chan.recv(0.1)
        if g is not None and want(g):
            return g
    raise TimeoutError("no matching guidance")


def test_services_flow_bad_goal_stays_up_and_recovers(cluster, tmp_path):
    teach = corridor_traversal(steps=10, objects_per_side=6, seed=2)
    path = str(save_map(build_map(teach), tmp_path / "corridor.map"))
    cluster.start("perception", "services.perception", {"IR_PERCEPTION_MAP_PATH": path})
    planner = cluster.start(
        "planner",
        "services.planner",
        {"IR_PLANNER_MAP_PATH": path, "IR_PLANNER_GOAL_OBJECT": str(GOAL)},
    )
    with cluster.bus() as bus:
        guidance = bus.channel(keys.GUIDANCE, Guidance)
        intent = bus.channel(keys.intent("planner"), Intent)
        g = _next_guidance(bus, guidance, teach, 0, lambda g: g.intent_valid)
        assert g.goal_object == GOAL and g.subgoal_from == "matched"
        assert g.instances.shape == (60, 80) and len(g.distances) == len(g.instance_ids)
        pi = wait_until(lambda: intent.try_recv(), 5, "planner intent")
        assert pi.source == "planner" and pi.vector is not None

        bus.publish(keys.GOAL, Goal(robot_id=bus.robot_id, object_id=4242))
        bad = _next_guidance(bus, guidance, teach, 1000, lambda g: not g.intent_valid)
        assert bad.subgoal_from == "none" and set(bad.distances) == {bad.outlier}
        wait_until(
            lambda: "goal object 4242 is not in map" in planner.log(), 5, "error in planner log"
        )
        assert "corridor.map" in planner.log() and planner.alive()

        bus.publish(keys.GOAL, Goal(robot_id=bus.robot_id, object_id=GOAL, map_path=path))
        good = _next_guidance(bus, guidance, teach, 2000, lambda g: g.intent_valid)
        assert good.goal_object == GOAL


def test_operator_cli_publishes_select_and_intent(cluster):
    with cluster.bus() as bus:
        sel = bus.channel(keys.INTENT_SELECT, IntentSelect)
        op = bus.channel(keys.intent("operator"), Intent)
        args = ["--connect", cluster.endpoint, "--robot-id", cluster.robot_id]

        def published() -> bool:
            r = CliRunner().invoke(
                intent_app, ["set", "--deg", "90", "--ttl", "2", "--select", *args]
            )
            assert r.exit_code == 0, r.output
            got = op.recv(0.3)
            return got is not None and got.frame == "robot" and math.isclose(got.angle, math.pi / 2)

        # Each CLI call is a fresh session; retry until the router has routed it to us.
        wait_until(published, 15, "operator intent from the CLI", step=0.05)
        s = sel.recv(1.0)
        assert s is not None and s.source == "operator"
        r = CliRunner().invoke(intent_app, ["use", "planner", *args])
        assert r.exit_code == 0, r.output
        wait_until(lambda: getattr(sel.recv(0.2), "source", None) == "planner", 5, "select planner")

        r = CliRunner().invoke(
            intent_app, ["set", "--deg", "90", "--frame", "world", "--ttl", "2", *args]
        )
        assert r.exit_code == 0
        w = wait_until(
            lambda: (m := op.recv(0.2)) is not None and m.frame == "world" and m, 5, "world intent"
        )
        assert math.isclose(w.angle, math.pi / 2) and w.vector is None and np.isclose(w.ttl_s, 2.0)
