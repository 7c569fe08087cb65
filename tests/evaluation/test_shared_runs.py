"""Jobs of different experiments that drive the same episode (Opposite at 0 deg, intent noise
at 0 deg, the ablation's full method: the main experiment's Imitate episodes) run once, and
each still gets its own row; the premise is checked by running both."""

from __future__ import annotations

import json

import pytest

from evaluation import bench
from evaluation.bench import BenchOptions, _Worker, run_bench, run_job
from evaluation.experiments import Job, jobs

SEED = 100002
LABELS = {"key", "experiment", "task", "episode_id", "wall_s", "noise_deg", "same_run_as"}


@pytest.fixture(scope="module")
def worker():
    return _Worker(scene_version=2)


def _same_run(a: dict, b: dict) -> bool:
    return {k: v for k, v in a.items() if k not in LABELS} == {
        k: v for k, v in b.items() if k not in LABELS
    }


def test_the_paper_experiments_share_their_imitate_runs():
    all_jobs = jobs(("main", "opposite", "noise", "ablation"), [SEED], episodes=3)
    runs = {j.run_key for j in all_jobs}
    # per episode index: Opposite 0 deg (4 methods), noise 0 deg and the ablation's full method
    assert len(all_jobs) - len(runs) == 3 * (4 + 1 + 1)
    assert (
        Job("main", "tango", SEED, "imitate").run_key
        == Job("opposite", "tango", SEED, "imitate", heading_offset_deg=0).run_key
    )
    assert (
        Job("main", "tango", SEED, "imitate").run_key
        != Job("opposite", "tango", SEED, "imitate", heading_offset_deg=60).run_key
    )
    assert (
        Job("main", "tango", SEED, "imitate").run_key
        != Job("main", "tango", SEED, "reverse").run_key
    )


def test_a_shared_run_gives_the_row_its_twin_would_have_made(worker, tmp_path, monkeypatch):
    monkeypatch.setattr(bench, "_W", worker)
    opts = BenchOptions(out_dir=tmp_path / "a", scene_version=2, max_steps=40)
    main = Job("main", "intentreact", SEED, "imitate")
    opposite = Job("opposite", "intentreact", SEED, "imitate", heading_offset_deg=0)
    noise = Job("noise", "intentreact", SEED, "imitate", noise_deg=0)
    alone = {j.experiment: run_job(j, opts) for j in (main, opposite, noise)}
    assert all("error" not in r for r in alone.values())
    assert _same_run(alone["main"], alone["opposite"]) and _same_run(alone["main"], alone["noise"])

    calls = []
    real = bench.run_job
    monkeypatch.setattr(bench, "run_job", lambda j, o: calls.append(j.key) or real(j, o))
    turned = Job("opposite", "intentreact", SEED, "imitate", heading_offset_deg=180)
    out = BenchOptions(out_dir=tmp_path / "b", scene_version=2, max_steps=40, workers=1)
    results = run_bench([main, opposite, noise, turned], out)
    assert calls == [main.key, turned.key]
    rows = {r["key"]: r for r in map(json.loads, results.read_text().splitlines())}
    assert set(rows) == {main.key, opposite.key, noise.key, turned.key}
    for job in (opposite, noise):
        shared, made = rows[job.key], alone[job.experiment]
        assert shared["same_run_as"] == main.key and "same_run_as" not in rows[main.key]
        assert {k: shared[k] for k in LABELS - {"wall_s", "same_run_as"}} == {
            k: made[k] for k in LABELS - {"wall_s", "same_run_as"}
        }
        assert _same_run(shared, made)
    assert not _same_run(rows[turned.key], rows[main.key])


def test_a_resumed_run_answers_new_twins_from_its_rows(worker, tmp_path, monkeypatch):
    monkeypatch.setattr(bench, "_W", worker)
    opts = BenchOptions(out_dir=tmp_path, scene_version=2, max_steps=10, workers=1)
    main = Job("main", "tango", SEED, "imitate")
    run_bench([main], opts)
    calls = []
    monkeypatch.setattr(bench, "run_job", lambda j, o: calls.append(j.key))
    opposite = Job("opposite", "tango", SEED, "imitate", heading_offset_deg=0)
    results = run_bench([main, opposite], opts)
    assert calls == []
    rows = [json.loads(line) for line in results.read_text().splitlines()]
    assert [r["key"] for r in rows] == [main.key, opposite.key]
    assert rows[1]["task"] == "opposite" and rows[1]["episode_id"] == f"{SEED}-opposite-0"
    assert _same_run(rows[0], rows[1])


def test_another_realization_still_shares_its_imitate_runs(worker, tmp_path, monkeypatch):
    """Realisation k turns the episode before its variant: Opposite at 0 deg still drives the
    main experiment's Imitate episode of the same realisation, step for step."""
    monkeypatch.setattr(bench, "_W", worker)
    drawn = BenchOptions(out_dir=tmp_path, scene_version=2, max_steps=40, realization=1)
    main = run_job(Job("main", "intentreact", SEED, "imitate"), drawn)
    opposite = run_job(Job("opposite", "intentreact", SEED, "imitate", heading_offset_deg=0), drawn)
    assert "error" not in main and main["realization"] == 1
    assert _same_run(main, opposite)
    plain = run_job(
        Job("main", "intentreact", SEED, "imitate"),
        BenchOptions(out_dir=tmp_path, scene_version=2, max_steps=40),
    )
    assert plain["travelled"] != main["travelled"]
