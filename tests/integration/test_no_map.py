"""No map, no motion: without a usable map and goal the real logics hold the robot still,
and the messages, stats and log say what is missing and the command that fixes it."""

from __future__ import annotations

import logging

import numpy as np

from services.controller.config import ControllerConfig
from services.controller.logic import ControllerLogic
from services.perception.config import PerceptionConfig
from services.perception.logic import PerceptionLogic
from services.planner.builder import build_map
from services.planner.config import PlannerConfig
from services.planner.logic import PlannerLogic
from services.planner.synthetic import corridor_traversal
from services.safety.config import SafetyConfig
from services.safety.logic import SafetyLogic
from services.safety.synthetic import Box, default_intrinsics, render_depth
from shared import keys
from shared.inproc import InProcess
from shared.mapfile import save_map
from shared.messages import CameraFrame, Guidance, VelocityCommand

INTR = default_intrinsics()


def _frame(seq: int) -> CameraFrame:
    depth = render_depth([Box(3.0, -1.0, 3.5, 1.0)], intrinsics=INTR)  # a wall 3 m ahead
    instances = np.zeros(depth.shape, np.int32)
    instances[100:140, 140:180] = 12
    return CameraFrame(
        seq=seq, stamp=0.25 * seq, depth=depth, instances=instances, intrinsics=INTR, pose=(0, 0, 0)
    )


def _stack(planner_cfg: PlannerConfig, method: str = "robohop") -> InProcess:
    return InProcess(
        {
            "perception": PerceptionLogic(
                PerceptionConfig(map_path=planner_cfg.map_path, max_age_s=0)
            ),
            "planner": PlannerLogic(planner_cfg),
            "controller": ControllerLogic(ControllerConfig(method=method, max_age_s=0)),
            "safety": SafetyLogic(SafetyConfig(max_age_s=0)),
        }
    )


def _run(stack: InProcess, n: int = 3) -> tuple[Guidance, VelocityCommand]:
    for seq in range(n):
        out = stack.publish(keys.FRAME, _frame(seq), now=0.25 * seq)
    g = next(m for k, m in out if k == keys.GUIDANCE)
    cmd = next(m for k, m in out if k == keys.CMD)
    return g, cmd


def test_no_map_holds_still_and_says_how_to_fix(caplog):
    stack = _stack(PlannerConfig(max_age_s=0))
    with caplog.at_level(logging.WARNING, logger="intentreact.safety"):
        g, cmd = _run(stack)
    assert "intentreact map build" in g.plan_error and "IR_PLANNER_MAP_PATH" in g.plan_error
    assert cmd.stopped and cmd.v == 0.0 and cmd.w == 0.0 and cmd.reason == "no_plan"
    safety = stack.cores["safety"].logic.stats_extra()
    assert safety["reasons"]["no_plan"] == 3 and "intentreact map build" in safety["hold"]
    assert stack.cores["controller"].logic.stats_extra()["holds"] == 3
    held = [r for r in caplog.records if "holding the robot" in r.getMessage()]
    assert len(held) == 1, "the reason is logged once, not per frame"


def test_goal_missing_from_the_map_holds_still(tmp_path):
    path = save_map(
        build_map(corridor_traversal(steps=6, objects_per_side=4)), tmp_path / "m.irmap"
    )
    stack = _stack(PlannerConfig(map_path=str(path), goal_object=4242, max_age_s=0))
    g, cmd = _run(stack)
    assert "goal object 4242 is not in map" in g.plan_error
    assert cmd.stopped and cmd.reason == "no_plan" and cmd.v == 0.0


def test_with_a_plan_the_robot_moves(tmp_path):
    teach = corridor_traversal(steps=6, objects_per_side=4)
    topo = build_map(teach)
    path = save_map(topo, tmp_path / "m.irmap")
    goal = int(topo.node_instance[-1])
    stack = _stack(PlannerConfig(map_path=str(path), goal_object=goal, max_age_s=0))
    g, cmd = _run(stack)
    assert g.plan_error == "" and cmd.reason != "no_plan"
