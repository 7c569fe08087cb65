"""DAgger end to end on the tiny config (version-2 scenes, width-8 nets): one round lowers the
loss on held-out on-policy states by more than fine-tuning on expert data alone does; the data
hold every state kind and version-2 building parts; training seeds >= 100000 are refused."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from services.sim.geodesic import Geodesic
from services.sim.scene import generate_scene
from training import dagger
from training.data import DataConfig, data_config, parse_mix
from training.dataset import STATE_KINDS, load_dir, load_shard, save_shard
from training.synthetic import make_synthetic


@pytest.fixture(scope="module")
def tiny_round(tmp_path_factory) -> tuple[dagger.DaggerConfig, dict]:
    out = tmp_path_factory.mktemp("dagger")
    cfg = dagger.get_config("tiny", rounds=1, out_dir=str(out), data_dir=str(out / "data"))
    return cfg, dagger.run(cfg)


@pytest.mark.timeout(240)
def test_one_round_lowers_held_out_on_policy_loss(tiny_round):
    cfg, rec = tiny_round
    r1 = rec["rounds"][1]
    assert r1["on_policy_samples"] > 0 and r1["heldout_samples"] > 0
    # the states the round-0 policy visited on the validation scene (never trained on)
    assert r1["heldout_loss"] <= 0.8 * r1["heldout_loss_before"], r1
    # a real check: fine-tuning the same steps on the expert data alone helps less
    out = Path(cfg.out_dir)
    tcfg = dagger.train_config_of(cfg)
    control = out / "control.pt"
    dagger.finetune(
        out / "round0" / "intentreact.pt",
        load_dir(cfg.data_dir, "scene*.npz"),
        cfg.finetune_steps,
        tcfg.joint_lr,
        tcfg,
        control,
        "control",
        {},
    )
    held = load_dir(out / "val_onpolicy" / "round0")
    assert r1["heldout_loss"] < 0.9 * dagger.loss_on(control, held)
    # record and plot per round; the baseline was trained on the same final samples
    saved = json.loads((out / dagger.RECORD_FILE).read_text())
    assert [e["round"] for e in saved["rounds"]] == [0, 1]
    assert (out / dagger.PLOT_FILE).stat().st_size > 5_000
    assert saved["final"]["none"]["finetune_steps"] == saved["final"]["film"]["finetune_steps"]


def test_version2_data_has_every_kind_and_building_parts(tiny_round):
    cfg, _ = tiny_round
    s = load_dir(cfg.data_dir, "scene*.npz")
    kinds = {STATE_KINDS[k] for k in np.unique(s.kind)}
    assert kinds == {"route", "doorway", "near_wall", "facing_away"}, kinds
    seed = int(s.scene_seed[0])
    scene = generate_scene(seed, 2)
    geo = Geodesic(scene)
    mine = s.take(s.scene_seed == seed)
    walls = {i for i, c in scene.categories.items() if c == "wall"}
    ids = set(map(int, mine.instance_ids[mine.instance_ids >= 0]))
    assert ids & walls and min(walls) >= 10  # wall segments are instances of their own
    assert not ids & set(scene.structure_ids)
    cells = geo.occupancy.to_cell(mine.pose[:, :2])
    clear = geo.clearance[cells[:, 0], cells[:, 1]]
    near = mine.kind == STATE_KINDS.index("near_wall")
    assert near.any() and np.all(clear[near] < cfg.data.near_wall_clearance)
    assert np.all(clear >= cfg.data.min_clearance)
    door = mine.kind == STATE_KINDS.index("doorway")
    centres = np.array([d.center for d in scene.doors])
    gap = np.min(np.linalg.norm(mine.pose[door, None, :2] - centres[None], axis=-1), axis=1)
    assert np.all(gap < 1.5)


def test_on_policy_shards_are_labelled_visited_states(tiny_round):
    cfg, rec = tiny_round
    shards = sorted(Path(cfg.data_dir).glob("dagger1-scene*.npz"))
    assert shards
    s = load_shard(shards[0])
    assert np.all(s.kind == STATE_KINDS.index("on_policy")) and np.isfinite(s.waypoints).all()
    np.testing.assert_allclose(np.linalg.norm(s.waypoints[..., 2:], axis=-1), 1.0, atol=1e-5)
    # rollouts never touch the loss monitor's scene nor the validation scenes
    seeds = {int(p.stem[-5:]) for p in shards}
    assert not seeds & set(cfg.val_seed_list())
    assert not seeds & set(rec["loss_monitor_scenes"])


def test_seeds_from_the_evaluation_range_are_refused():
    with pytest.raises(ValueError, match="evaluation-only"):
        dagger.get_config("tiny", seeds="99999-100001")
    with pytest.raises(ValueError, match="evaluation-only"):
        dagger.get_config("tiny", val_seeds="100000")
    with pytest.raises(ValueError, match="overlaps"):
        dagger.get_config("tiny", seeds="0-10", val_seeds="10-12")
    from training.cli import train_app

    res = CliRunner().invoke(train_app, ["data", "--seeds", "100000-100002", "-o", "/nonexistent"])
    assert res.exit_code != 0 and "evaluation-only" in res.output
    res = CliRunner().invoke(
        train_app, ["dagger", "--config", "tiny", "--rollout-tasks", "up,reverse"]
    )
    assert res.exit_code != 0 and "rollout_tasks=('up', 'reverse')" in res.output


def test_config_errors_name_the_bad_value():
    with pytest.raises(ValueError, match="scene_version=3"):
        DataConfig(scene_version=3)
    with pytest.raises(ValueError, match="'opposite'"):
        DataConfig(tasks=("opposite",))
    with pytest.raises(ValueError, match="'gps'"):
        DataConfig(localize="gps")
    with pytest.raises(ValueError, match="'window'"):
        parse_mix("route=1,window=2")
    assert parse_mix("route=0.5,doorway=0.5") == (0.5, 0.5, 0.0, 0.0)
    assert data_config(2).localizer == "position" and data_config(1).localizer == "pose"
    assert sum(replace(data_config(2), states_per_route=7).quota()) == 7


def test_version1_shards_still_load(tmp_path):
    s = make_synthetic(8)
    path = tmp_path / "old.npz"
    save_shard(path, s)
    with np.load(path) as z:  # rewrite as a version-1 shard: no ids, kind or task
        old = {k: z[k] for k in z.files if k not in ("instance_ids", "kind", "task")}
    old["version"] = np.int32(1)
    with open(path, "wb") as fh:
        np.savez_compressed(fh, **old)
    back = load_shard(path)
    assert np.all(back.kind == 0) and np.all(back.instance_ids == -1)
    np.testing.assert_array_equal(back.waypoints, s.waypoints)


def test_readme_rewrite_keeps_hand_written_sections(tmp_path):
    from training.report import write_readme

    cfg = {
        "data_dir": "d",
        "width": 8,
        "batch_size": 4,
        "lr": 1e-3,
        "joint_lr": 5e-4,
        "base_steps": 1,
        "film_steps": 1,
        "joint_steps": 1,
        "ablation_film_steps": 1,
        "ablation_joint_steps": 1,
    }
    summary = {
        "results": {"none": {"val_initial": 1.0, "val_final": 0.5, "seconds": 60.0}},
        "data": {"samples": 10, "scene_seeds": [0, 1], "val_scene_seeds": [1], "val_samples": 5},
        "config": cfg,
        "seconds_total": 60.0,
        "samples_per_s_base": 100.0,
    }
    (tmp_path / "train_summary.json").write_text(json.dumps(summary))
    (tmp_path / "README.md").write_text("# old\n\ngenerated\n\n## Full run plan\n\nkeep me\n")
    text = write_readme(tmp_path, None).read_text()
    assert text.endswith("## Full run plan\n\nkeep me\n") and "generated" not in text


@pytest.mark.timeout(180)
def test_estimated_rollouts_label_the_true_pose_of_frames_without_truth(tmp_path):
    """`train rollouts --perception estimated`: the camera frames carry no pose and no ids, the
    map is the segmenter's, and every state is labelled from the simulator's true pose."""
    from services.sim.episodes import make_episodes
    from services.sim.traversal import unmapped_goal
    from services.sim.world import Simulator
    from shared.mapfile import load_map

    weights = Path("weights/v2/intentreact.pt")
    res = dagger.collect(
        weights, [2], tmp_path, tasks=("imitate",), workers=1, keep_every=1, max_steps=24
    )
    assert res["errors"] == [] and res["episodes"] == 1 and res["perception"] == "estimated"
    assert sorted(p.name for p in (tmp_path / "maps").glob("*.irmap")) == [
        "est-v2-2-imitate-0.irmap"
    ]
    s = load_shard(tmp_path / "est-scene00002.npz")
    assert len(s) == res["states"] > 10 and np.all(s.kind == STATE_KINDS.index("on_policy"))
    scene = generate_scene(2, 2)
    sim = Simulator(scene)
    try:
        ep = make_episodes(2, "imitate", 1, geodesic=Geodesic(scene), refuse=unmapped_goal(sim))[0]
    finally:
        sim.close()
    np.testing.assert_allclose(s.pose[0], ep.start_pose, atol=1e-6)
    # the truth, not perception's estimate (a map image's position, the estimated yaw): the
    # robot drives between the map's images, and the poses follow it step by step
    images = load_map(tmp_path / "maps" / "est-v2-2-imitate-0.irmap").image_poses[:, :2]
    off = np.min(np.linalg.norm(s.pose[:, None, :2] - images[None], axis=-1), axis=1)
    assert np.mean(off > 0.03) > 0.5, off
    assert np.max(np.linalg.norm(np.diff(s.pose[:, :2], axis=0), axis=1)) < 0.15
    assert np.isfinite(s.waypoints).all()
    record = json.loads((tmp_path / "est-record.json").read_text())
    assert record["checkpoint"] == str(weights) and record["seeds"] == [2]


def test_rollouts_command_names_bad_values(tmp_path):
    from training.cli import train_app

    w = "weights/v2/intentreact.pt"
    cases = [
        (["--seeds", "100000"], "evaluation-only"),
        (["--perception", "lidar"], "perception='lidar'"),
        (["--place", "gps"], "place='gps'"),
        (["--tasks", "up"], "'up'"),
    ]
    for extra, message in cases:
        args = ["rollouts", "--from", w, "--seeds", "3", "--out-dir", str(tmp_path), *extra]
        res = CliRunner().invoke(train_app, args)
        assert res.exit_code == 2 and message in res.output, (extra, res.output)
    res = CliRunner().invoke(train_app, ["rollouts", "--from", str(tmp_path / "none.pt")])
    assert res.exit_code == 2 and "no checkpoint" in res.output
    assert not list(tmp_path.glob("*.npz"))
