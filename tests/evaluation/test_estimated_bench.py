"""The benchmark with estimated perception (the paper's learned-perception table): episodes
run in lock-step with frames that carry no truth, on maps built by the segmenter with their
feature files, rows say which perception and localiser made them, and a results file of one
perception is never resumed by another."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from evaluation import methods as method_registry
from evaluation.bench import BenchOptions, _regime, _Worker, done_keys, run_job, traced_job
from evaluation.experiments import Job
from services.perception.estimated.mapfeatures import features_path
from shared.mapfile import load_map

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
from localisation_error import pose_errors  # noqa: E402

SEED = 900  # a validation scene: the smoke runs the estimated pipeline, it scores nothing


@pytest.fixture(scope="module")
def worker():
    return _Worker(scene_version=2)


@pytest.mark.parametrize(
    ("place", "association", "back_views"),
    [("gt", "features", False), ("vlad", "features", False), ("gt", "depth", False),
     ("vlad", "features", True)],
)  # fmt: skip
def test_estimated_episodes_drive_on_estimated_maps(
    worker, tmp_path, monkeypatch, place, association, back_views
):
    monkeypatch.setattr("evaluation.bench._W", worker)
    opts = BenchOptions(
        out_dir=tmp_path,
        scene_version=2,
        max_steps=40,
        perception="estimated",
        place=place,
        association=association,
        back_views=back_views,
    )
    row, res = traced_job(Job("main", "intentreact", SEED, "imitate"), opts, record=True)
    assert row == {
        **run_job(Job("main", "intentreact", SEED, "imitate"), opts),
        "wall_s": row["wall_s"],
    }
    assert "error" not in row, row
    # every step records the pose perception estimated beside the true one
    errors = pose_errors(
        [s.pose for s in res.trajectory], [s.estimated_pose for s in res.trajectory]
    )
    assert len(errors["position_m"]) == len(res.trajectory)
    assert np.median(errors["position_m"]) < 3.0, errors  # loose: the localised place is near
    assert row["perception"] == "estimated" and row["place"] == place
    assert row.get("association", "features") == association
    assert row.get("back_views", False) == back_views
    assert row.get("track") == ("odometry" if place == "vlad" else None)  # GT-PR: the paper's
    # GT-PR runs the paper's refinement alone by default, VLAD-PR the free-path fallback
    assert row.get("path_fallback") == ("stuck" if place == "vlad" else None)
    # GT-PR turns toward a waypoint behind, VLAD-PR drives the path toward the intent
    assert row.get("behind_waypoint") == ("path" if place == "vlad" else None)
    assert "escape_wait" not in row  # the escape as the estimated tables were made
    assert "behind_waypoint_deg" not in row  # and the intent's range of 90 deg
    assert row["steps"] == 40 or row["success"], row
    assert row["travelled"] > 0.5, row  # it drove
    kind = ("" if association == "features" else f"{association}-") + ("back3-" * back_views)
    (map_path,) = (tmp_path / "maps").glob(f"est-{kind}v2-*.irmap")
    assert features_path(map_path).is_file()
    if back_views:  # the two views of each place are linked (nodes of images a place apart)
        topo = load_map(map_path)
        xy = topo.image_poses[:, :2]
        a, b = topo.node_image[topo.edge_src], topo.node_image[topo.edge_dst]
        same_place = (a != b) & (np.hypot(*(xy[a] - xy[b]).T) < 0.01)
        assert same_place.sum() >= topo.num_images // 4
    goal = int(map_path.with_name(map_path.name + ".goal").read_text())
    assert goal > 0


def test_each_perception_regime_has_its_own_fallback_default(tmp_path, monkeypatch):
    est = {"out_dir": tmp_path, "scene_version": 2, "perception": "estimated"}
    assert BenchOptions(**est, place="gt").path_fallback == "off"
    assert BenchOptions(**est, place="vlad").path_fallback == "stuck"
    assert BenchOptions(out_dir=tmp_path, scene_version=2).path_fallback == "blocked"
    assert BenchOptions(**est, place="gt", path_fallback="stuck").path_fallback == "stuck"
    # a waypoint behind with the intent ahead: the free path except with GT-PR
    assert BenchOptions(out_dir=tmp_path, scene_version=2).behind_waypoint == "path"
    assert BenchOptions(**est, place="vlad").behind_waypoint == "path"
    assert BenchOptions(**est, place="gt").behind_waypoint == "rotate"
    assert BenchOptions(**est, behind_waypoint="path").behind_waypoint == "path"
    # the spin escape waits for an open view with GT perception only (not run estimated)
    assert BenchOptions(out_dir=tmp_path, scene_version=2).escape_wait is True
    assert not BenchOptions(**est, place="vlad").escape_wait
    assert not BenchOptions(**est, place="gt").escape_wait
    assert BenchOptions(**est, escape_wait=True).escape_wait
    # the free path toward an intent up to 120 deg off with GT perception, 90 estimated
    assert BenchOptions(out_dir=tmp_path, scene_version=2).behind_waypoint_deg == 120.0
    assert BenchOptions(**est, place="vlad").behind_waypoint_deg == 90.0
    assert BenchOptions(**est, behind_waypoint_deg=150.0).behind_waypoint_deg == 150.0
    # GT-PR rows made with the fallback are refused by a default GT-PR run, and vice versa
    results = tmp_path / "results.jsonl"
    regime = {"scene_version": 2, "localize": "position", "perception": "estimated"}
    escape = {"escape": True, "escape_toward": "path", "escape_memory_s": 20.0}
    row = {"key": "g", "method": "intentreact", "place": "gt", **regime, **escape}
    results.write_text(json.dumps({**row, "path_fallback": "stuck"}) + "\n")
    with pytest.raises(SystemExit, match="--path-fallback stuck"):
        done_keys(results, BenchOptions(**est, place="gt"))
    results.write_text(json.dumps(row) + "\n")
    assert done_keys(results, BenchOptions(**est, place="gt")) == {"g"}
    # the command line leaves the choice to the regime unless told
    from typer.testing import CliRunner

    from intentreact.cli import build_app

    seen = []

    def stop(todo, opts):  # what the command would run with, then out before any episode
        seen.append(opts)
        raise SystemExit(0)

    monkeypatch.setattr("evaluation.bench.check_runnable", stop)
    args = ["bench", "--seeds", "900", "--experiments", "main", "--methods", "intentreact",
            "--allow-train-seeds", "--perception", "estimated", "--out", str(tmp_path / "o")]  # fmt: skip
    CliRunner().invoke(build_app(), [*args, "--place", "gt"])
    CliRunner().invoke(build_app(), [*args, "--place", "gt", "--path-fallback", "stuck"])
    CliRunner().invoke(build_app(), [*args, "--behind-waypoint", "path"])
    assert [o.path_fallback for o in seen] == ["off", "stuck", "off"]
    assert [o.behind_waypoint for o in seen] == ["rotate", "rotate", "path"]


def test_rows_of_another_perception_are_not_resumed(tmp_path):
    results = tmp_path / "results.jsonl"
    row = {
        "key": "k",
        "scene_version": 2,
        "localize": "position",
        "perception": "estimated",
        "place": "vlad",
        "track": "odometry",
        "reproject": True,
        "gate": True,
    }
    results.write_text(json.dumps(row) + "\n")
    est = BenchOptions(out_dir=tmp_path, scene_version=2, perception="estimated", place="vlad")
    assert done_keys(results, est) == {"k"}
    with pytest.raises(SystemExit, match="perception estimated"):
        done_keys(results, BenchOptions(out_dir=tmp_path, scene_version=2))
    with pytest.raises(SystemExit, match="place vlad"):
        done_keys(results, BenchOptions(out_dir=tmp_path, scene_version=2, perception="estimated"))


def test_rows_of_another_map_association_are_not_resumed(tmp_path):
    results = tmp_path / "results.jsonl"
    row = {"key": "k", "scene_version": 2, "localize": "position", "perception": "estimated"}
    results.write_text(json.dumps({**row, "place": "gt", "association": "depth"}) + "\n")
    est = {"out_dir": tmp_path, "scene_version": 2, "perception": "estimated"}
    assert done_keys(results, BenchOptions(**est, association="depth")) == {"k"}
    with pytest.raises(SystemExit, match="association depth"):
        done_keys(results, BenchOptions(**est))
    with pytest.raises(ValueError, match="association='sift'"):
        BenchOptions(**est, association="sift")


def test_rows_of_maps_with_back_views_are_not_resumed_without(tmp_path):
    results = tmp_path / "results.jsonl"
    row = {"key": "k", "scene_version": 2, "localize": "position", "perception": "estimated"}
    results.write_text(
        json.dumps(
            {**row, "place": "vlad", "back_views": True, "track": "odometry", "reproject": True}
            | {"gate": True}
        )
        + "\n"
    )
    est = {"out_dir": tmp_path, "scene_version": 2, "perception": "estimated", "place": "vlad"}
    assert done_keys(results, BenchOptions(**est, back_views=True)) == {"k"}
    with pytest.raises(SystemExit, match="back views True"):
        done_keys(results, BenchOptions(**est))
    with pytest.raises(ValueError, match="back_views"):
        BenchOptions(out_dir=tmp_path, scene_version=2, back_views=True)  # GT maps: no


def test_vlad_rows_made_without_odometry_tracking_are_not_resumed_with_it(tmp_path):
    """VLAD-PR rows made before the position was tracked lack "track": another regime."""
    results = tmp_path / "results.jsonl"
    row = {"key": "k", "scene_version": 2, "localize": "position", "perception": "estimated"}
    results.write_text(json.dumps({**row, "place": "vlad"}) + "\n")
    est = {"out_dir": tmp_path, "scene_version": 2, "perception": "estimated", "place": "vlad"}
    assert done_keys(results, BenchOptions(**est, track="off")) == {"k"}
    with pytest.raises(
        SystemExit, match="other settings: track off \\(this run: odometry\\), reproject False "
    ):
        done_keys(results, BenchOptions(**est))
    gt = tmp_path / "gt.jsonl"  # GT-PR rows never carry it: the paper's position
    gt.write_text(json.dumps({**row, "place": "gt"}) + "\n")
    assert done_keys(gt, BenchOptions(**{**est, "place": "gt"})) == {"k"}
    with pytest.raises(ValueError, match="track='gps'"):
        BenchOptions(**est, track="gps")
    tracked = tmp_path / "tracked.jsonl"  # calibrated odometry is a regime of its own
    tracked.write_text(json.dumps({**row, "place": "vlad", "track": "odometry"}) + "\n")
    with pytest.raises(
        SystemExit, match="other settings: track odometry \\(this run: calibrated\\)"
    ):
        done_keys(tracked, BenchOptions(**est, track="calibrated"))


def test_tracked_vlad_rows_made_without_reprojection_are_not_resumed_with_it(tmp_path):
    """Reprojection is VLAD-PR tracked's (on by default): rows made before it lack
    "reproject", another regime; GT-PR and untracked VLAD-PR never reproject."""
    results = tmp_path / "results.jsonl"
    row = {"key": "k", "scene_version": 2, "localize": "position", "perception": "estimated"}
    results.write_text(json.dumps({**row, "place": "vlad", "track": "odometry"}) + "\n")
    est = {"out_dir": tmp_path, "scene_version": 2, "perception": "estimated", "place": "vlad"}
    assert BenchOptions(**est).reprojecting
    assert done_keys(results, BenchOptions(**est, reproject=False, gate=False)) == {"k"}
    with pytest.raises(
        SystemExit, match="other settings: reproject False \\(this run: True\\); use"
    ):
        done_keys(results, BenchOptions(**est, gate=False))
    assert not BenchOptions(**est, track="off").reprojecting
    assert not BenchOptions(**{**est, "place": "gt"}).reprojecting
    method = method_registry.get("intentreact")
    assert _regime(BenchOptions(**est), method)["reproject"] is True
    assert "reproject" not in _regime(BenchOptions(**{**est, "place": "gt"}), method)


def test_tracked_vlad_rows_made_without_the_fix_gate_are_not_resumed_with_it(tmp_path):
    """The fix gate is VLAD-PR tracked's (on by default): rows made before it lack "gate",
    another regime; GT-PR and untracked VLAD-PR never gate."""
    results = tmp_path / "results.jsonl"
    row = {"key": "k", "scene_version": 2, "localize": "position", "perception": "estimated"}
    row |= {"place": "vlad", "track": "odometry", "reproject": True}
    results.write_text(json.dumps(row) + "\n")
    est = {"out_dir": tmp_path, "scene_version": 2, "perception": "estimated", "place": "vlad"}
    assert BenchOptions(**est).gating
    assert done_keys(results, BenchOptions(**est, gate=False)) == {"k"}
    with pytest.raises(
        SystemExit,
        match="other settings: gate False \\(this run: True\\); use",
    ):
        done_keys(results, BenchOptions(**est))
    assert not BenchOptions(**est, track="off").gating
    assert not BenchOptions(**{**est, "place": "gt"}).gating
    method = method_registry.get("intentreact")
    assert _regime(BenchOptions(**est), method)["gate"] is True
    assert "gate" not in _regime(BenchOptions(**est, gate=False), method)
    assert "gate" not in _regime(BenchOptions(**{**est, "place": "gt"}), method)


def test_rows_with_the_bases_odometry_say_so_and_its_measure_carries_the_pose(
    worker, tmp_path, monkeypatch
):
    """A base 30 % off its commands that measures its motion exactly (--odometry 0): what
    perception carries follows the truth more closely than the commands integrated, the rows
    name the odometry, and a file of one is never resumed by the other."""
    monkeypatch.setattr("evaluation.bench._W", worker)
    job = Job("main", "intentreact", SEED, "imitate")
    est = {"out_dir": tmp_path, "scene_version": 2, "perception": "estimated", "max_steps": 40}
    yaw_p90 = {}
    for odometry in (None, 0.0):
        opts = BenchOptions(**est, base_error=0.3, odometry=odometry)
        row, res = traced_job(job, opts, record=True)
        assert "error" not in row, row
        assert row.get("odometry") == odometry
        errors = pose_errors(
            [s.pose for s in res.trajectory], [s.estimated_pose for s in res.trajectory]
        )
        yaw_p90[odometry] = float(np.percentile(errors["yaw_deg"], 90))
    assert yaw_p90[0.0] < yaw_p90[None], yaw_p90
    results = tmp_path / "results.jsonl"
    results.write_text(json.dumps(row) + "\n")
    with pytest.raises(
        SystemExit,
        match="other settings: odometry 0.0 \\(this run: None\\); use",
    ):
        done_keys(results, BenchOptions(**est, base_error=0.3))
    with pytest.raises(ValueError, match="odometry=0.9"):
        BenchOptions(**est, odometry=0.9)


def test_estimated_perception_is_refused_where_it_cannot_run(tmp_path):
    with pytest.raises(ValueError, match="version-2"):
        BenchOptions(out_dir=tmp_path, scene_version=1, perception="estimated")
    with pytest.raises(ValueError, match="place='x'"):
        BenchOptions(out_dir=tmp_path, scene_version=2, perception="estimated", place="x")


def test_pose_errors_and_their_table_line():
    truth = [(0.0, 0.0, 0.0), (1.0, 0.0, 3.1), (2.0, 0.0, 0.0)]
    est = [(3.0, 4.0, 0.1), None, (2.0, 0.0, -3.1)]  # a frame without an estimate is left out
    e = pose_errors(truth, est)
    assert e["position_m"] == pytest.approx([5.0, 0.0])
    assert e["yaw_deg"] == pytest.approx([5.7296, 177.6169], abs=1e-3)  # wrapped
    from localisation_error import summary

    rows = [
        {"track": "odometry", "gate": True, "success": True, **e},
        {"track": "odometry", "gate": False, "success": False, **e},
        {"track": "off", "gate": False, "error": "x"},
    ]
    assert (
        summary(rows, "odometry")
        == "| odometry, gate | 1 | 2 | 2.50 / 4.50 | 50.0 % | 50.0 % | 91.7 / 160.4 | 100.0 |"
    )
    assert summary(rows, "odometry", gate=False).endswith("| 0.0 |")  # its own episodes
    assert summary(rows, "off") == "| off | 0 | – | – | – | – | – | – |"
