"""The closed-loop harness: metric golden numbers through a scripted episode, the
in-process path of every method, and in-process == distributed trajectories."""

from __future__ import annotations

import math

import numpy as np
import pytest

from evaluation import methods
from evaluation.bench import BenchOptions, _Worker, run_job
from evaluation.episode import CONTROL_DT, run_episode, sim_logic_for, summary_arrays
from evaluation.experiments import Job, jobs
from evaluation.metrics import summarize
from services.sim.episodes import Episode
from services.sim.geodesic import Geodesic
from services.sim.shapes import Box2, Geom, Room, Scene, SceneObject
from services.sim.world import Simulator
from shared import keys
from shared.inproc import InProcess
from shared.messages import CameraFrame, VelocityCommand
from shared.service import Logic


def corridor_with_cabinet() -> Scene:
    t = 0.1
    walls = [
        Box2(-t, -t, 10 + t, 0),
        Box2(-t, 2, 10 + t, 2 + t),
        Box2(-t, -t, 0, 2 + t),
        Box2(10, -t, 10 + t, 2 + t),
    ]
    cab = SceneObject(
        10,
        "cabinet",
        (9.7, 1.0),
        (0.6, 1.0, 1.0),
        math.pi,
        (Geom("box", (9.7, 1.0, 0.5), (0.3, 0.5, 0.5), (0.6, 0.4, 0.2, 1)),),
    )
    return Scene(
        seed=-3,
        bounds=Box2(-t, -t, 10 + t, 2 + t),
        walls=walls,
        doors=[],
        rooms=[Room("corridor", Box2(0, 0, 10, 2))],
        objects=[cab],
    )


class Scripted(Logic):
    """A stand-in for the four services: a fixed velocity for every frame."""

    def __init__(self, v: float, w: float) -> None:
        self.inputs = {keys.FRAME: (CameraFrame, "latest")}
        self.outputs = {keys.CMD: VelocityCommand}
        self.v, self.w = v, w

    def handle(self, key, msg, now):
        return [(keys.CMD, VelocityCommand(**msg.header(), v=self.v, w=self.w))]


def test_metric_golden_numbers_through_the_harness():
    scene = corridor_with_cabinet()
    sim, geo = Simulator(scene), Geodesic(scene)
    start = np.array([1.0, 1.0, 0.0])
    ell = geo.distance_to_object((1.0, 1.0), 10)
    # goal region starts 1 m before the cabinet face at x = 9.4 (grid cells of 5 cm)
    assert ell == pytest.approx(9.4 - 1.0 - 1.0, abs=0.06)
    ep = Episode(-3, "imitate", 0, start, 10, (9.7, 1.0), np.array([start]), ell)
    straight = run_episode(
        ep, InProcess({"s": Scripted(0.4, 0.0)}), sim_logic_for(sim, geo), "scripted"
    )
    per_step = 0.4 * CONTROL_DT
    assert straight.success and straight.collisions == 0
    assert straight.steps == math.ceil((ell - 0.025) / per_step) or straight.steps == math.ceil(
        ell / per_step
    )
    assert straight.travelled == pytest.approx(per_step * straight.steps, abs=0.02)  # spin-up lag
    spinning = run_episode(
        ep, InProcess({"s": Scripted(0.0, 0.5)}), sim_logic_for(sim, geo, 20), "scripted"
    )
    assert not spinning.success and spinning.steps == 20 and spinning.travelled < 1e-3
    assert spinning.final_distance == pytest.approx(ell)
    s = summarize(**summary_arrays([straight, spinning]))
    spl_straight = ell / max(straight.travelled, ell)
    assert s.sr == 0.5
    assert s.spl == pytest.approx(spl_straight / 2, abs=1e-12)
    # Soft-SPL: the straight run made full progress, the spinning one none
    assert s.sspl == pytest.approx(spl_straight / 2, abs=1e-12)
    assert s.mean_steps == straight.steps
    # the inverted ratio of the public ObjectReact script would report SPL == SR here
    assert s.spl < s.sr
    sim.close()


@pytest.fixture(scope="module")
def worker():
    return _Worker()


SMOKE_SEEDS = (100000, 100001)


@pytest.mark.parametrize("method", list(methods.METHODS))
def test_four_episode_smoke_of_every_method(method, tmp_path_factory, worker, monkeypatch):
    m = methods.get(method)
    if m.weights_path is not None and not m.weights_path.exists():
        pytest.fail(f"{m.weights_path} missing: train with 'intentreact train run --config full'")
    out = tmp_path_factory.getbasetemp() / "smoke"  # maps are shared between methods
    monkeypatch.setattr("evaluation.bench._W", worker)
    todo = [j for j in jobs(("main",), list(SMOKE_SEEDS)) if j.task in ("imitate", "reverse")]
    todo = [Job("smoke", method, j.scene_seed, j.task) for j in todo if j.method == "robohop"]
    assert len(todo) == 4
    rows = [run_job(j, BenchOptions(out_dir=out, max_steps=25)) for j in todo]
    for r in rows:
        assert "error" not in r, r
        assert r["method"] == method and 1 <= r["steps"] <= 25
        assert r["initial_distance"] >= 5.0 and r["shortest"] > 0
        assert 0 <= r["travelled"] < 25 * 0.5 * CONTROL_DT + 1e-6  # never faster than v_max
    assert any(r["travelled"] > 0.05 for r in rows), "the robot never moved"


@pytest.mark.parametrize("method,seed", [("robohop", 100002), ("intentreact", 100003)])
def test_in_process_and_distributed_trajectories_are_identical(method, seed, tmp_path):
    from evaluation.distributed import run_distributed
    from evaluation.stack import StackOptions, build_stack, map_for
    from services.sim.episodes import make_episodes
    from services.sim.scene import generate_scene

    scene = generate_scene(seed)
    sim, geo = Simulator(scene), Geodesic(scene)
    ep = make_episodes(seed, "imitate", 1, geodesic=geo)[0]
    map_path = map_for(ep, sim, tmp_path / "maps")
    m = methods.get(method)
    inproc = run_episode(
        ep,
        build_stack(m, map_path, ep.goal_object),
        sim_logic_for(sim, geo, 30),
        method,
        record=True,
    )
    sim.close()
    dist = run_distributed(
        Job("main", method, seed, "imitate"),
        ep,
        ep,
        map_path,
        StackOptions(),
        30,
        tmp_path / "logs",
    )
    a = np.array([r.pose for r in inproc.trajectory])
    b = np.array([r.pose for r in dist.trajectory])
    assert a.shape == b.shape == (30, 3)
    assert np.abs(a[-1, :2] - a[0, :2]).max() > 0.1, "the robot did not move: nothing compared"
    np.testing.assert_array_equal(a, b)
    assert inproc.travelled == dist.travelled


def test_in_process_episode_runs_under_a_robot_id_from_the_environment(monkeypatch, tmp_path):
    """Messages carry no default robot id: the runtime injects the configured one, so a shell
    with IR_ROBOT_ID set still runs (before, every message was rejected as another robot's)."""
    from evaluation.stack import build_stack, map_for
    from services.sim.episodes import make_episodes
    from services.sim.scene import generate_scene

    monkeypatch.setenv("IR_ROBOT_ID", "r7")
    scene = generate_scene(100000)
    sim, geo = Simulator(scene), Geodesic(scene)
    ep = make_episodes(100000, "imitate", 1, geodesic=geo)[0]
    stack = build_stack(methods.get("robohop"), map_for(ep, sim, tmp_path), ep.goal_object)
    res = run_episode(ep, stack, sim_logic_for(sim, geo, 12), "robohop")
    sim.close()
    assert res.steps == 12 and res.travelled > 0.1
    for name, core in stack.cores.items():
        assert core.counters.rejected == {}, (name, core.counters.rejected)
    assert {m.robot_id for _, m in stack.log} == {"r7"}
    # a message built with no robot id (as any logic builds them) gets the runtime's
    frame = next(m for k, m in stack.log if k == keys.FRAME).model_copy(update={"robot_id": ""})
    out = stack.publish(keys.FRAME, frame)
    assert any(k == keys.CMD for k, _ in out), [k for k, _ in out]
