"""Job lists: episodes per scene, and the Opposite variant built by the sim's one function."""

from __future__ import annotations

import math

import numpy as np
import pytest

from evaluation.experiments import (
    BENCH_EPISODES,
    MAIN_METHODS,
    MAIN_TASKS,
    Job,
    jobs,
    parse_episodes,
)
from services.sim.episodes import Episode, opposite_episode


def test_three_episodes_per_scene_and_task():
    main = jobs(("main",), [100000, 100001], episodes=3)
    assert len(main) == 2 * 3 * len(MAIN_TASKS) * len(MAIN_METHODS)
    assert {j.index for j in main} == {0, 1, 2}
    assert len({j.key for j in main}) == len(main)
    assert jobs(("main",), [100000]) == [j for j in main if j.index == 0 and j.scene_seed == 100000]
    with pytest.raises(ValueError, match="episodes per scene must be >= 1, got 0"):
        jobs(("main",), [100000], episodes=0)


def test_episodes_per_experiment():
    # the bench's default: 3 for main and Opposite, 1 for the noise sweep and the ablation
    per = parse_episodes(BENCH_EPISODES)
    assert per == {"*": 3, "noise": 1, "ablation": 1}
    todo = jobs(("main", "opposite", "noise", "ablation"), [100000], episodes=per)
    indices = {e: {j.index for j in todo if j.experiment == e} for e in ("main", "opposite")}
    assert indices == {"main": {0, 1, 2}, "opposite": {0, 1, 2}}
    assert {j.index for j in todo if j.experiment in ("noise", "ablation")} == {0}
    assert jobs(("main",), [100000], episodes=parse_episodes("2")) == jobs(
        ("main",), [100000], episodes=2
    )
    for bad, says in [
        ("3,nois=1", "unknown experiment 'nois'"),
        ("3,noise=x", "'x' is not a whole number"),
        ("noise=1", "no count for the other experiments; e.g. 3,noise=1"),
        ("3,noise=1,noise=2", "names 'noise' twice"),
    ]:
        with pytest.raises(ValueError, match=says):
            parse_episodes(bad)
    with pytest.raises(ValueError, match="got 0 for noise"):
        jobs(("noise",), [100000], episodes=parse_episodes("3,noise=0"))


def test_opposite_variant_turns_only_the_start_heading():
    ep = Episode(5, "imitate", 0, np.array([1.0, 2.0, 3.0]), 12, (0, 0), np.zeros((2, 3)), 6.0)
    job = Job("opposite", "intentreact", 5, "imitate", heading_offset_deg=180)
    turned, bias = job.variant(ep)
    assert bias == 0.0 and turned.task == "opposite"
    assert abs(turned.heading_offset_deg) == 180.0
    again = opposite_episode(ep, turned.heading_offset_deg)
    assert np.array_equal(again.start_pose, turned.start_pose)
    assert math.isclose(abs(math.remainder(turned.start_pose[2] - 3.0, 2 * math.pi)), math.pi)
    assert turned.start_pose[:2].tolist() == [1.0, 2.0] and turned.goal_object == 12


def test_contact_experiment_runs_tango_through_the_bev_on_the_main_episodes():
    from evaluation.experiments import CONTACT_METHODS, EXPERIMENTS, PAPER_EXPERIMENTS
    from evaluation.methods import get

    contact = jobs(("contact",), [100000], episodes=3)
    main = jobs(("main",), [100000], episodes=3)
    assert {j.method for j in contact} == set(CONTACT_METHODS) == {"tango+bev"}
    assert {(j.task, j.index) for j in contact} == {(j.task, j.index) for j in main}
    m = get("tango+bev")
    assert m.controller == "tango" and m.refine and m.weights is None
    # the bench's default runs the paper's experiments only
    assert "contact" in EXPERIMENTS and "contact" not in PAPER_EXPERIMENTS


def test_bound_experiment_runs_the_geodesic_expert_on_the_main_episodes():
    from evaluation.experiments import BOUND_METHODS, EXPERIMENTS, PAPER_EXPERIMENTS
    from evaluation.methods import get

    bound = jobs(("bound",), [100000], episodes=3)
    main = jobs(("main",), [100000], episodes=3)
    assert {j.method for j in bound} == set(BOUND_METHODS) == {"expert", "expert+bev"}
    assert {(j.task, j.index) for j in bound} == {(j.task, j.index) for j in main}
    assert len(bound) == 2 * len(main) // len({j.method for j in main})
    raw, safe = get("expert"), get("expert+bev")
    assert raw.controller == safe.controller == "expert" and raw.weights is None
    assert safe.refine and not raw.refine
    assert "bound" in EXPERIMENTS and "bound" not in PAPER_EXPERIMENTS


def test_bench_refuses_a_bad_episode_count_before_running_anything(tmp_path):
    from typer.testing import CliRunner

    from intentreact.cli import build_app

    out = tmp_path / "bench"
    args = ["bench", "--seeds", "100000", "--out", str(out), "--episodes"]
    res = CliRunner().invoke(build_app(), [*args, "3,nosie=1"])
    assert res.exit_code == 2 and "unknown experiment 'nosie'" in res.output
    assert not out.exists()


def test_a_realization_turns_only_the_start_heading_by_a_tiny_reproducible_angle():
    from evaluation.experiments import REALIZATION_DEG, realized

    ep = Episode(5, "imitate", 0, np.array([1.0, 2.0, 3.0]), 12, (0, 0), np.zeros((2, 3)), 6.0)
    assert realized(ep, 0) is ep
    turns = {}
    for k in (1, 2, 3):
        r = realized(ep, k)
        assert r.start_pose[:2].tolist() == [1.0, 2.0] and r.task == "imitate"
        assert (r.goal_object, r.shortest_path_length, r.heading_offset_deg) == (12, 6.0, 0.0)
        turns[k] = math.degrees(math.remainder(r.start_pose[2] - 3.0, 2 * math.pi))
        assert 0.0 < abs(turns[k]) <= REALIZATION_DEG
        assert np.array_equal(realized(ep, k).start_pose, r.start_pose)  # reproducible
    assert len(set(turns.values())) == 3  # each realisation its own draw
    other = Episode(6, "imitate", 0, np.array([1.0, 2.0, 3.0]), 12, (0, 0), np.zeros((2, 3)), 6.0)
    assert realized(other, 1).start_pose[2] != realized(ep, 1).start_pose[2]
    assert ep.start_pose[2] == 3.0  # the episode itself is left as it was
    with pytest.raises(ValueError, match="realization=-1"):
        realized(ep, -1)


def test_a_job_rebuilt_from_its_row_key_draws_what_the_benchmark_drew():
    ep = Episode(5, "imitate", 0, np.array([1.0, 2.0, 3.0]), 12, (0, 0), np.zeros((2, 3)), 6.0)
    # the committed evaluation rows' draws (results/bench_v2_wait): bias and Opposite's sign
    for index, bias in ((0, 24.22137202640046), (2, -10.37500612253299)):
        job = Job("noise", "intentreact", 100000, "imitate", index, noise_deg=30)
        assert job.variant(ep)[1] == pytest.approx(bias, abs=1e-12)
    opposite = Job("opposite", "intentreact", 100000, "imitate", 0, heading_offset_deg=180)
    assert opposite.variant(ep)[0].heading_offset_deg == -180.0
    # bench/failure_census.py rebuilds the jobs of a results file from its rows' keys
    drawn = jobs(("opposite", "noise"), [100000, 100001], episodes=3)
    assert sum(j.variant(ep)[1] != 0 for j in drawn) > 10
    for job in drawn:
        again = Job.from_key(job.key)
        assert again.key == job.key
        (ep_a, bias_a), (ep_b, bias_b) = job.variant(ep), again.variant(ep)
        assert (bias_b, ep_b.heading_offset_deg) == (bias_a, ep_a.heading_offset_deg), job.key
