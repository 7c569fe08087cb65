"""Golden numbers for tables.md from hand-made rows, missing cells, SSPL drop, intervals and
paired differences, plots, JSONL."""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import re

import numpy as np
import pytest

from evaluation.episode import EpisodeResult, StepRecord
from evaluation.report import (
    headline,
    load_rows,
    paired_differences,
    plot_noise,
    plot_opposite,
    plot_paired,
    sspl_drop,
    summarize_rows,
    write_tables,
)
from evaluation.trajectory_plot import plot_trajectory
from services.planner.builder import build_map
from services.sim.episodes import make_episodes
from services.sim.scene import generate_scene
from services.sim.traversal import render_traversal
from services.sim.world import Simulator

_n = 0


def row(
    exp: str,
    method: str,
    task: str = "imitate",
    ok: bool = True,
    ell: float = 10.0,
    p: float = 10.0,
    d0: float = 10.0,
    dt: float = 0.0,
    steps: int = 100,
    offset: float = 0.0,
    **extra,
) -> dict:
    """One row exactly as EpisodeResult.row() writes it (plus what the bench adds)."""
    global _n
    _n += 1
    r = EpisodeResult(
        episode_id=f"{100000 + _n}-{task}-0",
        scene_seed=100000 + _n,
        task=task,
        index=0,
        method=method,
        experiment=exp,
        success=ok,
        steps=steps,
        shortest=ell,
        travelled=p,
        initial_distance=d0,
        final_distance=dt,
        collisions=0,
        heading_offset_deg=offset,
    ).row()
    return {**r, **extra}


def three(exp: str, method: str, **kw) -> list[dict]:
    """2 successes + 1 failure: SR 66.7, SPL (0.8 + 1 + 0) / 3 = 60.0,
    SSPL (0.8 + 1 + 0.5 * 0.5) / 3 = 68.3, mean steps of successes (100 + 60) / 2 = 80.0."""
    return [
        row(exp, method, ok=True, ell=10, p=12.5, steps=100, **kw),
        row(exp, method, ok=True, ell=8, p=8, d0=8, steps=60, **kw),
        row(exp, method, ok=False, ell=10, p=20, dt=5, steps=300, **kw),
    ]


@pytest.fixture()
def rows() -> list[dict]:
    out = three("main", "intentreact")  # Imitate only: other tasks missing
    out += [row("main", "objectreact", ok=True, ell=10, p=20, steps=200)]  # 100 / 50 / 50
    out += three("opposite", "objectreact", offset=0.0)
    # SSPL 0.2 at +-180: drop = (1 - 0.2 / 0.68333) * 100 = 70.7
    out += [row("opposite", "objectreact", ok=False, p=10, dt=8, offset=s * 180.0) for s in (1, -1)]
    out += [row("noise", "intentreact", noise_deg=a) for a in (0, 0, 10)]
    out += [row("noise", "intentreact", ok=False, dt=10, noise_deg=10)]
    out += three("ablation", "intentreact")
    for r, c in zip(out[-3:], (0, 5, 7), strict=True):
        r["collisions"] = c  # mean 4.0 contacts per episode
    return out


def test_summary_golden(rows):
    s = summarize_rows(rows)[("main", "intentreact", "imitate")]
    assert s.n == 3
    assert s.sr == pytest.approx(2 / 3)
    assert s.spl == pytest.approx(0.6)
    assert s.sspl == pytest.approx(2.05 / 3)
    assert s.mean_steps == pytest.approx(80.0)
    opp = summarize_rows([r for r in rows if r["experiment"] == "opposite"], ("method", "offset"))
    assert opp[("objectreact", 180)].n == 2  # both signs pooled by magnitude
    assert opp[("objectreact", 180)].sspl == pytest.approx(0.2)


def test_sspl_drop(rows):
    opp = summarize_rows([r for r in rows if r["experiment"] == "opposite"], ("method", "offset"))
    ref = opp[("objectreact", 0)]
    assert sspl_drop(opp[("objectreact", 180)], ref) == pytest.approx((1 - 0.2 / (2.05 / 3)) * 100)
    assert sspl_drop(ref, ref) == 0.0
    assert sspl_drop(opp[("objectreact", 180)], None) is None


def test_tables_golden(rows, tmp_path):
    md = write_tables(rows, tmp_path / "tables.md").read_text()
    lines = md.splitlines()
    main = next(ln for ln in lines if ln.startswith("| intentreact |") and "·" in ln)
    assert main == "| intentreact | 66.7 / 60.0 / 68.3 · 80.0 | – | – | – |"
    assert "| objectreact | 100.0 / 50.0 / 50.0 · 200.0 | – | – | – |" in lines
    assert "| robohop | – | – | – | – |" in lines  # missing method: dashes, no crash
    assert "N = 1–3 episodes per cell." in md
    opp = next(
        ln
        for ln in lines
        if ln.startswith("| objectreact |") and "°" not in ln and " / 0.0 / " in ln
    )
    assert opp == "| objectreact | 60.0 / 68.3 / 0.0 / 80.0 | – | – | – | 0.0 / 20.0 / 70.7 / – |"
    assert "| 0° | 100.0 | 100.0 | 100.0 | 1.00 |" in lines
    assert "| 10° | 50.0 | 50.0 | 50.0 | 0.50 |" in lines
    assert "| 5° | – | – | – | – |" in lines
    assert "| both (IntentReact) | 80.0 | 66.7 | 60.0 | 68.3 | 4.0 |" in lines
    # the fixture's methods ran different scenes: no paired interval, and the note says why
    assert "| Imitate | +10.0 | – † | ≥ +0 | met |" in lines
    assert "| Shortcut | – | – | ≥ +10 | – |" in lines
    assert "| Imitate | objectreact | – | – † | – † |" in lines
    note = next(ln for ln in lines if ln.startswith("† Imitate, intentreact vs objectreact:"))
    assert re.search(r"3 only in a: (main\|\d+\|imitate\|0\|0\|0, ){2}main\|\d+\|imitate", note)
    assert re.search(r"1 only in b: main\|\d+\|imitate\|0\|0\|0 ", note)
    # per-cell intervals: a 3-episode resample repeats one episode with P = 1/27 > 2.5%, so
    # the interval runs from the smallest to the largest episode (SSPL terms 0.8, 1, 0.25)
    assert "| intentreact | 66.7 [0.0, 100.0] / 60.0 [0.0, 100.0] | – | – | – |" in lines
    assert "| objectreact | 100.0 [100.0, 100.0] / 50.0 [50.0, 50.0] | – | – | – |" in lines
    assert (
        "| objectreact | 60.0 [0.0, 100.0] / 68.3 [25.0, 100.0] | – | – | – | 0.0 [0.0, 0.0] / 20.0 [20.0, 20.0] |"
        in lines
    )


def paired_rows() -> list[dict]:
    """Main Imitate on scenes 1-3 and Opposite 180° (both signs) on scenes 4-5, every method
    on the same episodes: intentreact always succeeds, robohop never, tango on scene 1 only,
    objectreact exactly like intentreact."""
    out = []
    for m, wins in (("intentreact", 5), ("robohop", 0), ("tango", 1), ("objectreact", 5)):
        for i, seed in enumerate((1, 2, 3)):
            out.append(row("main", m, ok=i < wins, dt=0 if i < wins else 10, scene_seed=seed))
        for seed, sign in ((4, 1), (5, -1)):
            ok = wins == 5
            out.append(
                row("opposite", m, ok=ok, dt=0 if ok else 10, offset=sign * 180.0, scene_seed=seed)
            )
    return out


def test_paired_tables_golden(tmp_path):
    lines = write_tables(paired_rows(), tmp_path / "t.md").read_text().splitlines()
    assert (
        "| Imitate | robohop | 3 | +100.0 [+100.0, +100.0] * | +100.0 [+100.0, +100.0] * |" in lines
    )
    # differences [0, 1, 1]: resample means 0..1 in thirds, P(0) = 1/27 > 2.5%, so 0 is inside
    assert "| Imitate | tango | 3 | +66.7 [+0.0, +100.0] | +66.7 [+0.0, +100.0] |" in lines
    assert "| Imitate | objectreact | 3 | +0.0 [+0.0, +0.0] | +0.0 [+0.0, +0.0] |" in lines
    assert "| Alt Goal | robohop | – | – | – |" in lines  # no rows: a dash, no note
    assert "| 180° | robohop | 2 | +100.0 [+100.0, +100.0] * | +100.0 [+100.0, +100.0] * |" in lines
    assert "| Imitate | +0.0 | [+0.0, +0.0] | ≥ +0 | met |" in lines
    assert "| Opposite 180° | +0.0 | [+0.0, +0.0] | ≥ +10 | NOT met |" in lines
    assert not any(ln.startswith("†") for ln in lines)


def test_paired_mismatch_refused_or_intersected(tmp_path):
    rows = paired_rows() + [row("main", "intentreact", ok=True, scene_seed=9)]
    refused = paired_differences(rows, "spl")[("main", "imitate", "tango")]
    assert isinstance(refused, str) and "1 only in a: main|9|imitate|0|0|0" in refused
    md = write_tables(rows, tmp_path / "t.md", intersect=True).read_text()
    assert (
        "| Imitate | tango | 3 (1 unpaired) | +66.7 [+0.0, +100.0] | +66.7 [+0.0, +100.0] |" in md
    )


def test_headline_opposite_180(rows):
    rows = rows + [row("opposite", "intentreact", ok=True, ell=10, p=10, offset=180.0)]
    figures = {name: (d, need) for name, d, need in headline(rows)}
    assert figures["Opposite 180°"] == (pytest.approx(100.0), 10.0)  # 100 - 0 SPL points


def test_empty_rows_do_not_crash(tmp_path):
    md = write_tables([], tmp_path / "t.md").read_text()
    assert "N = 0 episodes (no results)." in md
    assert plot_opposite([], tmp_path / "o.png").stat().st_size > 0
    assert plot_paired([], tmp_path / "p.png").stat().st_size > 0


def test_plots_write_pngs(rows, tmp_path):
    rows = rows + [
        row("opposite", m, offset=o, p=10 + o / 30)
        for m in ("intentreact", "tango")
        for o in (0, 60, 120, 150, 180)
    ]
    for f in (
        plot_opposite(rows, tmp_path / "opposite.png"),
        plot_noise(rows, tmp_path / "noise.png"),
        plot_paired(rows + paired_rows(), tmp_path / "paired.png"),
    ):
        data = f.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_load_rows_skips_malformed(rows, tmp_path, caplog):
    good = rows[:4]
    lines = [json.dumps(r) for r in good[:2]] + ["{not json", json.dumps({"method": "x"}), "[1, 2]"]
    lines += ["", json.dumps(good[2]), json.dumps(good[3])]
    path = tmp_path / "results.jsonl"
    path.write_text("\n".join(lines) + "\n")
    with caplog.at_level(logging.WARNING):
        loaded = load_rows(path)
    assert loaded == good
    assert "line 3 skipped" in caplog.text and "line 4 skipped" in caplog.text
    assert "line 5 skipped" in caplog.text and "3 malformed line(s)" in caplog.text


def test_load_rows_resume_keeps_last(tmp_path):
    first = row("main", "tango", ok=False, dt=3)
    again = {**first, "success": True, "final_distance": 0.0}
    path = tmp_path / "r.jsonl"
    path.write_text(json.dumps(first) + "\n" + json.dumps(again) + "\n")
    assert load_rows(path) == [again]
    with pytest.raises(FileNotFoundError, match="intentreact bench"):
        load_rows(tmp_path / "missing.jsonl")


def test_trajectory_plot_real_scene(tmp_path):
    scene = generate_scene(100000)
    ep = make_episodes(100000, "imitate", 1)[0]
    route = ep.teach_route[::3]
    traj = [
        StepRecord(
            pose=tuple(float(v) for v in pose),
            v=0.3,
            w=0.0,
            intent=(math.cos(0.5), math.sin(0.5)),
            intent_valid=i % 2 == 0,
            refined=False,
            stopped=False,
            raw_waypoint=(0.2, 0.0),
            refined_waypoint=(0.2, 0.0),
        )
        for i, pose in enumerate(route)
    ]
    travelled = float(np.sum(np.hypot(*np.diff(route[:, :2], axis=0).T)))
    result = EpisodeResult(
        episode_id=ep.episode_id,
        scene_seed=ep.scene_seed,
        task=ep.task,
        index=0,
        method="intentreact",
        experiment="main",
        success=True,
        steps=len(traj),
        shortest=ep.shortest_path_length,
        travelled=travelled,
        initial_distance=ep.shortest_path_length,
        final_distance=0.0,
        collisions=0,
        trajectory=traj,
    )
    topo = build_map(render_traversal(Simulator(scene), ep.teach_route[::4]))
    out = plot_trajectory(scene, ep, result, tmp_path / "traj.png", map_topo=topo, intent_every=2)
    assert out.read_bytes()[:4] == b"\x89PNG" and out.stat().st_size > 20_000
    with pytest.raises(ValueError, match="record=True"):
        plot_trajectory(scene, ep, dataclasses.replace(result, trajectory=[]), tmp_path / "x.png")


def test_learned_perception_table_golden():
    from evaluation.report import learned_perception_table

    est = {"perception": "estimated"}
    rows = [
        row("main", "intentreact", "imitate", ok=True, ell=10, p=20, place="gt", **est),
        row("main", "intentreact", "imitate", ok=False, dt=5.0, place="gt", **est),
        row("main", "robohop", "imitate", ok=False, dt=10.0, place="gt", **est),
        row("main", "intentreact", "reverse", ok=True, place="vlad", **est),
        row("main", "objectreact", "imitate", ok=True),  # GT perception: not in this table
    ]
    lines = learned_perception_table(rows)
    table = lines[: lines.index("", 2)]  # the cells; the paired differences follow
    body = [ln for ln in table if ln.startswith("| ") and "Method" not in ln]
    assert body == [
        "| robohop (GT-PR) | 0.0 / 0.0 / 0.0 | – | – | – |",
        "| intentreact (GT-PR) | 50.0 / 25.0 / 50.0 | – | – | – |",
        "| intentreact (VLAD-PR) | – | – | – | 100.0 / 100.0 / 100.0 |",
    ]


def test_load_rows_keeps_each_perception_setting_of_an_episode(tmp_path):
    est = {"perception": "estimated"}
    rows = [
        row("main", "intentreact", ok=True, place="gt", **est),
        row("main", "intentreact", ok=False, place="vlad", **est),
    ]
    rows[1]["episode_id"] = rows[0]["episode_id"]  # the same episode, two localisers
    again = dict(rows[1], success=True)  # a resumed re-run of the VLAD-PR episode
    path = tmp_path / "r.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in [*rows, again]))
    got = load_rows(path)
    assert sorted((r["place"], r["success"]) for r in got) == [("gt", True), ("vlad", True)]


def test_tables_of_estimated_runs_compare_gt_pr_and_list_both_localisers(tmp_path):
    est = {"perception": "estimated"}
    rows = [
        row("main", "intentreact", ok=True, ell=10, p=20, place="gt", **est),
        row("main", "intentreact", ok=False, dt=5.0, place="gt", **est),
        row("main", "intentreact", ok=True, place="vlad", **est),
    ]
    text = write_tables(rows, tmp_path / "t.md").read_text()
    main = text.split("## Main comparison (estimated perception, GT-PR)")[1].split("##")[0]
    assert "| intentreact | 50.0 / 25.0 / 50.0" in main  # the VLAD-PR row is not mixed in
    learned = text.split("## Learned perception")[1]
    assert "intentreact (GT-PR)" in learned and "intentreact (VLAD-PR) | 100.0" in learned


def test_back_view_rows_are_their_own_setting_and_a_vlad_run_is_named_so(tmp_path):
    est = {"perception": "estimated"}
    fwd = row("main", "intentreact", "reverse", ok=False, dt=5.0, place="vlad", **est)
    back = dict(fwd, success=True, final_distance=0.0, back_views=True)  # same episode
    path = tmp_path / "r.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in (fwd, back)))
    got = load_rows(path)
    assert sorted((bool(r.get("back_views")), r["success"]) for r in got) == [
        (False, False),
        (True, True),
    ]
    text = write_tables(got, tmp_path / "t.md").read_text()
    # only VLAD-PR rows: the main table pairs the forward-only ones and says which they are
    main = text.split("## Main comparison (estimated perception, VLAD-PR)")[1].split("##")[0]
    assert "| intentreact | – | – | – | 0.0 / 0.0 / 50.0 · – |" in main
    learned = text.split("## Learned perception")[1]
    assert "| intentreact (VLAD-PR) | – | – | – | 0.0 / 0.0 / 50.0 |" in learned
    assert "| intentreact (VLAD-PR, back views) | – | – | – | 100.0 / 100.0 / 100.0 |" in learned


def test_contact_table_golden(rows, tmp_path):
    """Share of main episodes with any contact step, and mean contact steps, per cell."""
    rows = [dict(r) for r in rows]
    main_ir = [r for r in rows if r["experiment"] == "main" and r["method"] == "intentreact"]
    for r, c in zip(main_ir, (0, 3, 9), strict=True):
        r["collisions"] = c
    from evaluation.report import contact_rates

    assert contact_rates(main_ir)["intentreact", "imitate"] == pytest.approx((200 / 3, 4.0, 3))
    lines = write_tables(rows, tmp_path / "tables.md").read_text().splitlines()
    assert "| intentreact | 67 % · 4.0 | – | – | – |" in lines
    assert "| objectreact | 0 % · 0.0 | – | – | – |" in lines


def test_contact_free_section_pairs_tango_through_the_bev_with_the_main_episodes(tmp_path):
    outcomes = {  # method -> (experiment, success per episode, contact steps)
        "intentreact": ("main", (True, True, False), 0),
        "tango": ("main", (True, True, True), 4),
        "tango+bev": ("contact", (True, False, False), 0),
    }
    rows = []
    for method, (exp, oks, hits) in outcomes.items():
        for k, ok in enumerate(oks):
            r = row(exp, method, ok=ok, ell=10, p=10 if ok else 20, dt=0 if ok else 5)
            rows.append(r | {"scene_seed": 200 + k, "episode_id": f"{200 + k}-imitate-0"})
            rows[-1]["collisions"] = hits
    text = write_tables(rows, tmp_path / "tables.md").read_text()
    section = text.split("## Contact-free TANGO")[1]
    assert "| tango | 100.0 / 100.0 / 100.0 · 100.0 · 100 % |" in section
    assert "| tango+bev | 33.3 / 33.3 / 50.0 · 100.0 · 0 % |" in section
    assert "| Imitate | tango+bev | 3 | +33.3 [" in section  # IntentReact 2 of 3, it 1 of 3
    assert "| Imitate | tango | 3 | -33.3 [" in section
    # a contact run cut short pairs what it has and says how many it lacks
    part = write_tables(rows[:-1], tmp_path / "part.md").read_text()
    assert "| Imitate | tango+bev | 2 (1 unpaired) | +50.0 [" in part
    # without contact rows there is no such section
    plain = write_tables([r for r in rows if r["experiment"] == "main"], tmp_path / "p.md")
    assert "Contact-free" not in plain.read_text()


def test_bound_section_pairs_intentreact_with_the_expert_on_the_main_episodes(tmp_path):
    outcomes = {  # method -> (experiment, success per episode)
        "intentreact": ("main", (True, False, False)),
        "tango": ("main", (True, True, False)),
        "expert": ("bound", (True, True, True)),
        "expert+bev": ("bound", (True, True, False)),
    }
    rows = []
    for method, (exp, oks) in outcomes.items():
        for k, ok in enumerate(oks):
            r = row(exp, method, ok=ok, ell=10, p=10 if ok else 20, dt=0 if ok else 5)
            rows.append(r | {"scene_seed": 300 + k, "episode_id": f"{300 + k}-imitate-0"})
    text = write_tables(rows, tmp_path / "tables.md").read_text()
    section = text.split("## The geodesic expert as a bound (experiment `bound`)")[1]
    assert "| expert | 100.0 / 100.0 / 100.0 · 100.0 · 0 % |" in section
    assert "| expert+bev | 66.7 / 66.7 / 75.0 · 100.0 · 0 % |" in section
    assert "| tango | 66.7 / 66.7 / 75.0 · 100.0 · 0 % |" in section
    assert "| Imitate | expert | 3 | -66.7 [" in section  # IntentReact 1 of 3
    assert "| Imitate | expert+bev | 3 | -33.3 [" in section
    assert "| Imitate | tango |" not in section  # the main table pairs TANGO already
    plain = write_tables([r for r in rows if r["experiment"] == "main"], tmp_path / "p.md")
    assert "as a bound" not in plain.read_text()


def test_tracked_vlad_rows_are_their_own_setting_paired_against_gt_pr(tmp_path):
    """VLAD-PR rows tracked by odometry get their own line, and the learned-perception
    section pairs each IntentReact setting with each GT-PR method over the same episodes."""
    from evaluation.report import learned_perception_table

    est = {"perception": "estimated"}
    gt_ir = row("main", "intentreact", ok=False, dt=5.0, place="gt", **est)
    gt_or = dict(gt_ir, method="objectreact", success=True, final_distance=0.0)
    vlad = dict(gt_ir, place="vlad")  # the same episode, untracked: failed
    tracked = dict(vlad, track="odometry", success=True, final_distance=0.0)
    calibrated = dict(vlad, track="calibrated")  # failed, as untracked
    reprojected = dict(tracked, reproject=True, success=False)  # a setting of its own
    gated = dict(reprojected, gate=True, success=True, final_distance=0.0)  # and another
    lines = learned_perception_table([gt_ir, gt_or, vlad, tracked, calibrated, reprojected, gated])
    assert (
        "| intentreact (VLAD-PR, odometry between PnP fixes, map nodes reprojected, jumping "
        "fixes confirmed) | 100.0 / 100.0 " in "\n".join(lines)
    )
    assert (
        "| intentreact (VLAD-PR, odometry between PnP fixes, map nodes reprojected) | 0.0 / 0.0 "
        in "\n".join(lines)
    )
    assert (
        "| intentreact (VLAD-PR, calibrated odometry between PnP fixes) | 0.0 / 0.0 / 50.0 |"
        in "\n".join(lines)
    )
    assert "| intentreact (VLAD-PR) | 0.0 / 0.0 / 50.0 | – | – | – |" in lines
    assert (
        "| intentreact (VLAD-PR, odometry between PnP fixes) | 100.0 / 100.0 / 100.0 | – | – | – |"
        in lines
    )
    paired = {ln.split(" | ")[0]: ln for ln in lines if " − " in ln}
    assert paired["| intentreact (GT-PR) − objectreact (GT-PR)"].split(" | ")[1] == (
        "-100.0 [-100.0, -100.0] * / -100.0 [-100.0, -100.0] * (1)"
    )
    line = paired["| intentreact (VLAD-PR, odometry between PnP fixes) − intentreact (GT-PR)"]
    assert line.split(" | ")[1] == "+100.0 [+100.0, +100.0] * / +100.0 [+100.0, +100.0] * (1)"
    assert line.split(" | ")[2] == "–"  # no Alt Goal rows
    assert "| intentreact (GT-PR) − intentreact (GT-PR)" not in paired


def test_report_merges_results_files_a_later_row_replacing_an_earlier(tmp_path):
    from typer.testing import CliRunner

    from intentreact.cli import build_app

    est = {"perception": "estimated"}
    methods = ("robohop", "tango", "objectreact", "intentreact")
    gt = [row("main", m, ok=m == "objectreact", dt=5.0, place="gt", **est) for m in methods]
    for r in gt[1:]:
        r["episode_id"] = gt[0]["episode_id"]
    vlad = dict(gt[-1], place="vlad", track="odometry", success=False)
    again = dict(vlad, success=True, final_distance=0.0)  # a later run of that episode
    a, b, c = (tmp_path / n for n in ("a.jsonl", "b.jsonl", "c.jsonl"))
    a.write_text("".join(json.dumps(r) + "\n" for r in gt))
    b.write_text(json.dumps(vlad) + "\n")
    c.write_text(json.dumps(again) + "\n")
    res = CliRunner().invoke(
        build_app(), ["report", str(a), str(b), str(c), "--out", str(tmp_path / "rep")]
    )
    assert res.exit_code == 0, res.output
    text = (tmp_path / "rep" / "tables.md").read_text()
    learned = text.split("## Learned perception")[1]
    assert "| intentreact (VLAD-PR, odometry between PnP fixes) | 100.0 / 100.0 / 100.0" in learned
    assert (tmp_path / "rep" / "paired.png").exists()
    missing = CliRunner().invoke(build_app(), ["report", str(tmp_path / "none.jsonl")])
    words = missing.output.replace("│", " ").split()  # the error box wraps at any width
    assert missing.exit_code == 2 and "does not exist" in " ".join(words), missing.output
