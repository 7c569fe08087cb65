"""Closed-loop smoke with the shipped weights: on a development scene the trainer never saw
(one of its validation scenes, 170..199), the full IntentReact stack reaches the goal of an
Opposite-180 episode, where the robot starts facing away from the route."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest

from evaluation.episode import run_episode, sim_logic_for
from evaluation.methods import get
from evaluation.stack import StackOptions, build_stack, map_for
from services.controller.config import WEIGHTS_DIR
from services.sim.episodes import make_episodes
from services.sim.geodesic import Geodesic
from services.sim.scene import generate_scene
from services.sim.world import Simulator

SEED = 173  # a validation scene of the shipped training run (weights/README.md)
OPPOSITE_180 = 4  # episode index with OPPOSITE_OFFSETS_DEG[4] = 180 deg


def run(seed: int, method: str, cache: Path):
    scene = generate_scene(seed)
    sim, geo = Simulator(scene), Geodesic(scene)
    try:
        ep = make_episodes(seed, "opposite", OPPOSITE_180 + 1, geodesic=geo)[OPPOSITE_180]
        assert abs(ep.heading_offset_deg) == 180.0
        stack = build_stack(
            get(method), map_for(ep, sim, cache), ep.goal_object, StackOptions(threads=2)
        )
        return run_episode(ep, stack, sim_logic_for(sim, geo), method)
    finally:
        sim.close()


@pytest.mark.timeout(300)
def test_intentreact_reaches_goal_facing_away():
    if not (WEIGHTS_DIR / "intentreact.pt").is_file():
        pytest.fail(
            "weights/intentreact.pt missing: train it with `intentreact train run --config full`"
        )
    with tempfile.TemporaryDirectory() as tmp:
        r = run(SEED, "intentreact", Path(tmp))
    assert r.success, (r.steps, r.initial_distance, r.final_distance)
    assert r.steps < 300 and r.final_distance == 0.0
