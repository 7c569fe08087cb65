"""Refactors must not move the benchmark: a sample of committed result rows (every method
family and experiment, scene 100001) is reproduced, wall time aside. On the CPU that made them
the rows come out bit for bit; on another (an AMD EPYC of this kind, say) torch's and numpy's
float kernels differ in the last bits, which a trajectory amplifies to about 1e-5 m of
distance travelled, so this test lets float fields move by TOLERANCE metres while success,
steps and contacts must be equal. The full check over scenes 100000-100003 is
`bench/reproduce.py` (bit for bit by default)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from evaluation.bench import BenchOptions, _Worker, run_job
from evaluation.experiments import Job

REPO = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("reproduce", REPO / "bench" / "reproduce.py")
reproduce = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(reproduce)

SEED = 100001
TOLERANCE = 1e-3  # metres; seen across CPUs: up to 1e-5
JOBS = [
    Job("main", "intentreact", SEED, "imitate"),
    Job("main", "tango", SEED, "shortcut"),
    Job("opposite", "objectreact", SEED, "imitate", heading_offset_deg=180),
    Job("noise", "intentreact", SEED, "imitate", noise_deg=30),
    Job("ablation", "concat", SEED, "imitate"),
]


@pytest.mark.timeout(600)
def test_committed_rows_are_reproduced(tmp_path, monkeypatch):
    reference = reproduce.rows_by_key(REPO / "results/bench/results.jsonl", {SEED})
    monkeypatch.setattr("evaluation.bench._W", _Worker())
    fresh = {}
    for job in JOBS:
        row = run_job(job, BenchOptions(out_dir=tmp_path, **reproduce.COMMITTED))
        fresh[row["key"]] = {k: v for k, v in row.items() if k not in reproduce.IGNORED}
    wanted = {k: reference[k] for k in fresh}
    assert reproduce.compare(wanted, fresh, TOLERANCE) == []


def test_compare_names_the_changed_field():
    a = {"k": {"steps": 10, "success": True}}
    assert reproduce.compare(a, {"k": {"steps": 11, "success": True}}) == ["k: {'steps': (10, 11)}"]
    assert reproduce.compare(a, {}) == ["missing in the fresh run: k"]
    m = {"k": {"travelled": 6.2082495919, "steps": 10}}
    near = {"k": {"travelled": 6.2082496141, "steps": 10}}
    assert reproduce.compare(m, near) == ["k: {'travelled': (6.2082495919, 6.2082496141)}"]
    assert reproduce.compare(m, near, tolerance=1e-3) == []
    assert reproduce.compare(m, {"k": {"travelled": 6.21, "steps": 10}}, tolerance=1e-3) != []
    assert reproduce.compare(a, {"k": {"steps": 11, "success": True}}, tolerance=5.0) != []
