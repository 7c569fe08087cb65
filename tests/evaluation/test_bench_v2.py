"""The benchmark on HM3D-like (version 2) scenes: maps keep walls, doors and frames as nodes,
perception localises by position only, rows say which regime made them, and a results
file of one regime is never resumed by the other."""

from __future__ import annotations

import json

import numpy as np
import pytest

from evaluation.bench import BenchOptions, _Worker, done_keys, run_job
from evaluation.experiments import Job
from shared.mapfile import load_map

SEED = 100002


@pytest.fixture(scope="module")
def worker():
    return _Worker(scene_version=2)


def test_version_2_rows_and_maps(worker, tmp_path, monkeypatch):
    monkeypatch.setattr("evaluation.bench._W", worker)
    opts = BenchOptions(out_dir=tmp_path, scene_version=2, max_steps=15)
    rows = [run_job(Job("main", m, SEED, "imitate"), opts) for m in ("robohop", "intentreact")]
    for r in rows:
        assert "error" not in r, r
        assert r["scene_version"] == 2 and r["localize"] == "position"
        assert 1 <= r["steps"] <= 15
    assert "weights" not in rows[0] and rows[1]["weights"] == "weights/v2/intentreact.pt"
    # the free-path fallback before the side search is on by default on version-2 scenes and
    # named on the rows of methods that refine
    assert "path_fallback" not in rows[0] and rows[1]["path_fallback"] == "blocked"
    # the spin escape is on by default and named on the rows of methods that refine, with
    # where it heads (rows of the first escape, toward the most open direction, lack that)
    assert "escape" not in rows[0] and rows[1]["escape"] is True
    assert "escape_toward" not in rows[0] and rows[1]["escape_toward"] == "path"
    assert "escape_memory_s" not in rows[0] and rows[1]["escape_memory_s"] == 20.0
    assert "escape_wait" not in rows[0] and rows[1]["escape_wait"] is True
    # and a waypoint behind with the intent ahead drives the free path toward the intent
    assert "behind_waypoint" not in rows[0] and rows[1]["behind_waypoint"] == "path"
    assert "behind_waypoint_deg" not in rows[0] and rows[1]["behind_waypoint_deg"] == 120.0
    paper = BenchOptions(out_dir=tmp_path, scene_version=2, max_steps=15, path_fallback="off")
    for m in ("robohop", "intentreact"):  # the paper's refinement alone names none
        assert "path_fallback" not in run_job(Job("main", m, SEED, "imitate"), paper)
    (map_path,) = (tmp_path / "maps").glob("v2-*.irmap")
    topo = load_map(map_path)
    scene = worker.scene_obj
    assert scene.version == 2
    building = {int(i) for i in topo.node_instance} & {b.id for b in scene.building}
    assert len(building) >= 5, "wall segments / doors / frames should be map nodes in version 2"


def test_the_geodesic_expert_bound_drives_to_the_goal(worker, tmp_path, monkeypatch):
    """The `bound` experiment's controller is the training labels' expert at the true pose:
    through the safety layer it reaches the goal without a contact step; executed raw (the
    control law toward the 2 m waypoint, as the unrefined methods) it gets nearer the goal
    along a path no longer than the shortest (it cuts corners into what it touches)."""
    monkeypatch.setattr("evaluation.bench._W", worker)
    opts = BenchOptions(out_dir=tmp_path, scene_version=2)
    raw, safe = (run_job(Job("bound", m, SEED, "imitate"), opts) for m in ("expert", "expert+bev"))
    for r in (raw, safe):
        assert "error" not in r and "weights" not in r, r
    assert safe["success"] and safe["collisions"] == 0 and safe["escape"] is True, safe
    assert raw["final_distance"] < 0.5 * raw["initial_distance"], raw
    assert raw["travelled"] <= raw["shortest"] and raw["collisions"] > 0, raw


def test_a_traced_job_records_each_step_with_the_safety_layers_reason(
    worker, tmp_path, monkeypatch
):
    from evaluation.bench import traced_job

    monkeypatch.setattr("evaluation.bench._W", worker)
    opts = BenchOptions(out_dir=tmp_path, scene_version=2, max_steps=12)
    row, res = traced_job(Job("main", "intentreact", SEED, "imitate"), opts, record=True)
    assert row == run_job(Job("main", "intentreact", SEED, "imitate"), opts) | {
        "wall_s": row["wall_s"]
    }
    assert len(res.trajectory) == row["steps"] == 12
    reasons = {s.reason.split("+")[0] for s in res.trajectory}
    assert reasons and reasons <= {
        "free",
        "path",
        "rotate",
        "pulled_back",
        "slid",
        "detour",
        "escape",
        "turn_in_place",
        "no_free_space",
    }, reasons
    assert traced_job(Job("main", "intentreact", SEED, "imitate"), opts)[1].trajectory == []


def test_an_expert_bound_without_its_controller_is_refused(tmp_path):
    from evaluation.bench import run_bench
    from evaluation.methods import get
    from evaluation.stack import build_stack

    with pytest.raises(ValueError, match="expert\\+bev.*expert controller"):
        build_stack(get("expert+bev"), tmp_path / "none.irmap", 3)
    # nor where its controller cannot be handed over or the pose is not the true one
    job = [Job("bound", "expert+bev", SEED, "imitate")]
    for bad in ({"distributed": True}, {"perception": "estimated"}):
        opts = BenchOptions(out_dir=tmp_path / "out", scene_version=2, **bad)
        with pytest.raises(ValueError, match="expert\\+bev.*in-process with GT perception"):
            run_bench(job, opts)
    assert not (tmp_path / "out").exists()  # refused before anything ran


def test_results_of_another_regime_are_not_resumed(tmp_path):
    results = tmp_path / "results.jsonl"
    results.write_text(json.dumps({"key": "a", "scene_version": 2, "localize": "position"}) + "\n")
    assert done_keys(results, BenchOptions(out_dir=tmp_path, scene_version=2)) == {"a"}
    with pytest.raises(
        SystemExit,
        match="other settings: scene version 2 \\(this run: 1\\), localiser position \\(this run: pose\\); use another --out",
    ):
        done_keys(results, BenchOptions(out_dir=tmp_path))
    with pytest.raises(ValueError, match="localize='gps'"):
        BenchOptions(out_dir=tmp_path, localize="gps")


def test_rows_refined_another_way_are_not_resumed(tmp_path, monkeypatch):
    assert BenchOptions(out_dir=tmp_path, scene_version=2).path_fallback == "blocked"
    assert BenchOptions(out_dir=tmp_path, scene_version=1).path_fallback == "stuck"
    with pytest.raises(ValueError, match="path_fallback='always'"):
        BenchOptions(out_dir=tmp_path, path_fallback="always")
    results = tmp_path / "results.jsonl"
    regime = {"scene_version": 2, "localize": "position"}
    rows = [
        {"key": "t", "method": "tango", **regime},  # no refinement: any fallback may resume
        # the fallback before the side search + the escape along the free path (today's
        # defaults on version-2 scenes)
        {
            "key": "i",
            "method": "intentreact",
            "path_fallback": "blocked",
            "escape": True,
            "escape_toward": "path",
            "escape_memory_s": 20.0,
            "escape_wait": True,
            "behind_waypoint": "path",
            "behind_waypoint_deg": 120.0,
            **regime,
        },
        {"key": "e", "method": "retired", "error": "x", **regime},  # unknown: not judged
    ]
    results.write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert done_keys(results, BenchOptions(out_dir=tmp_path, scene_version=2)) == {"t", "i", "e"}
    stuck = BenchOptions(out_dir=tmp_path, scene_version=2, path_fallback="stuck")
    with pytest.raises(
        SystemExit, match="with path fallback 'blocked', this run with path fallback 'stuck'"
    ):
        done_keys(results, stuck)
    paper = tmp_path / "paper.jsonl"  # the paper's refinement alone: rows name no fallback
    row = {"key": "p", "method": "intentreact", "escape": True, "escape_toward": "path"}
    row |= {"escape_wait": True, "behind_waypoint": "path", "behind_waypoint_deg": 120.0}
    paper.write_text(json.dumps(row | {"escape_memory_s": 20.0, **regime}) + "\n")
    with pytest.raises(
        SystemExit, match="with path fallback 'off', this run with path fallback 'blocked'"
    ):
        done_keys(paper, BenchOptions(out_dir=tmp_path, scene_version=2))
    assert done_keys(paper, BenchOptions(out_dir=tmp_path, scene_version=2, path_fallback="off"))
    # rows made before the spin escape (no "escape") are never mixed with rows made with it
    with pytest.raises(
        SystemExit,
        match="rows made with the spin escape, this run without the spin escape.*--escape\\)",
    ):
        done_keys(results, BenchOptions(out_dir=tmp_path, scene_version=2, escape=False))
    older = tmp_path / "older.jsonl"
    refined = {"path_fallback": "blocked", "behind_waypoint": "path", **regime}
    refined["behind_waypoint_deg"] = 120.0
    older.write_text(json.dumps({"key": "o", "method": "intentreact", **refined}) + "\n")
    with pytest.raises(
        SystemExit,
        match="made without the spin escape, this run with the spin escape.*--no-escape\\)",
    ):
        done_keys(older, BenchOptions(out_dir=tmp_path, scene_version=2))
    assert done_keys(older, BenchOptions(out_dir=tmp_path, scene_version=2, escape=False)) == {"o"}
    # rows of an escape that headed elsewhere (the first one, toward the most open direction,
    # named no direction) are another regime too
    first = tmp_path / "first.jsonl"
    waits = {"escape": True, "escape_wait": True}
    first.write_text(json.dumps({"key": "f", "method": "intentreact", **waits, **refined}))
    with pytest.raises(
        SystemExit,
        match="escape heading 'open', this run with escape heading 'path'.*--escape-toward open",
    ):
        done_keys(first, BenchOptions(out_dir=tmp_path, scene_version=2))
    opened = BenchOptions(out_dir=tmp_path, scene_version=2, escape_toward="open")
    assert done_keys(first, opened) == {"f"}
    with pytest.raises(
        SystemExit, match="escape heading 'path', this run with escape heading 'open'"
    ):
        done_keys(results, opened)
    with pytest.raises(ValueError, match="escape_toward='west'"):
        BenchOptions(out_dir=tmp_path, escape_toward="west")
    # rows of the path escape without its floor memory are another regime again
    forgetful = tmp_path / "forgetful.jsonl"
    row = {"key": "m", "method": "intentreact", **waits, "escape_toward": "path", **refined}
    forgetful.write_text(json.dumps(row) + "\n")
    with pytest.raises(
        SystemExit, match="escape memory 0.0, this run with escape memory 20.0.*--escape-memory 0.0"
    ):
        done_keys(forgetful, BenchOptions(out_dir=tmp_path, scene_version=2))
    no_memory = BenchOptions(out_dir=tmp_path, scene_version=2, escape_memory_s=0.0)
    assert done_keys(forgetful, no_memory) == {"m"}
    with pytest.raises(SystemExit, match="escape memory 20.0, this run with escape memory 0.0"):
        done_keys(results, no_memory)
    default = BenchOptions(out_dir=tmp_path, scene_version=2)

    def made_before(field: str, key: str, refused: str, resumed: BenchOptions) -> None:
        """Rows that lack `field` (made before it) are refused by a default run, saying
        `refused`, and resumed by a run `resumed` at the value they were made with."""
        older = tmp_path / f"{key}.jsonl"
        row = {k: v for k, v in rows[1].items() if k != field} | {"key": key}
        older.write_text(json.dumps(row) + "\n")
        with pytest.raises(SystemExit, match=refused):
            done_keys(older, default)
        assert done_keys(older, resumed) == {key}

    # rows of the escape that gave up with nothing open in view (made before the wait)
    no_wait = BenchOptions(out_dir=tmp_path, scene_version=2, escape_wait=False)
    waited = "made without the escape's wait for an open view, this run with.*--no-escape-wait"
    made_before("escape_wait", "w", waited, no_wait)
    # rows of the free path toward an intent within 90 deg (made before 120) name no range
    at_90 = BenchOptions(out_dir=tmp_path, scene_version=2, behind_waypoint_deg=90.0)
    ranged = "behind waypoint's intent range 90.0, this run with.* 120.0.*--behind-waypoint-deg 90"
    made_before("behind_waypoint_deg", "n", ranged, at_90)
    with pytest.raises(SystemExit, match="intent range 120.0, this run with.* 90.0"):
        done_keys(results, at_90)
    with pytest.raises(ValueError, match="behind_waypoint_deg=200"):
        BenchOptions(out_dir=tmp_path, behind_waypoint_deg=200)
    with pytest.raises(ValueError, match="escape_memory_s=-1"):
        BenchOptions(out_dir=tmp_path, escape_memory_s=-1)
    # rows that turned on the spot toward a waypoint behind (they name no behind_waypoint)
    # are another regime than rows that drove the free path toward the intent
    rotated = tmp_path / "rotated.jsonl"
    row = {"key": "r", "method": "intentreact", **waits, "escape_toward": "path"}
    rotated.write_text(json.dumps(row | {"path_fallback": "stuck", "escape_memory_s": 20.0}))
    with pytest.raises(
        SystemExit, match="behind waypoint 'rotate', this run with behind waypoint 'path'"
    ):
        done_keys(rotated, BenchOptions(out_dir=tmp_path))
    turning = BenchOptions(out_dir=tmp_path, behind_waypoint="rotate")
    assert done_keys(rotated, turning) == {"r"}
    with pytest.raises(
        SystemExit, match="behind waypoint 'path', this run with behind waypoint 'rotate'"
    ):
        done_keys(
            results, BenchOptions(out_dir=tmp_path, scene_version=2, behind_waypoint="rotate")
        )
    with pytest.raises(ValueError, match="behind_waypoint='reverse'"):
        BenchOptions(out_dir=tmp_path, behind_waypoint="reverse")
    # and the setting reaches the safety service's config
    from evaluation import methods
    from evaluation.stack import StackOptions, service_configs

    cfgs = service_configs(
        methods.get("intentreact"), tmp_path / "m.irmap", 1, StackOptions(path_fallback="off")
    )
    assert cfgs["safety"].path_fallback == "off"
    monkeypatch.setenv("IR_SAFETY_PATH_FALLBACK", "off")  # the bench's setting wins
    cfgs = service_configs(methods.get("intentreact"), tmp_path / "m.irmap", 1, StackOptions())
    assert cfgs["safety"].path_fallback == "stuck" and cfgs["safety"].path_toward == "intent"
    # version-2 scenes with GT perception: before the side search (where it was chosen)
    v2 = StackOptions(scene_version=2, localize="position")
    cfgs2 = service_configs(methods.get("intentreact"), tmp_path / "m.irmap", 1, v2)
    assert cfgs2["safety"].path_fallback == "blocked"
    v2_est = StackOptions(scene_version=2, perception="estimated")
    cfgs2 = service_configs(methods.get("intentreact"), tmp_path / "m.irmap", 1, v2_est)
    assert cfgs2["safety"].path_fallback == "stuck"
    assert cfgs["safety"].escape_turns == 1.0 and cfgs["safety"].escape_toward == "path"
    assert cfgs["safety"].escape_memory_s == 20.0 and cfgs["safety"].behind_waypoint == "path"
    cfgs = service_configs(
        methods.get("intentreact"), tmp_path / "m.irmap", 1, StackOptions(behind_waypoint="rotate")
    )
    assert cfgs["safety"].behind_waypoint == "rotate"
    # the intent's range: 120 deg on version-2 scenes with GT perception, 90 where it was not
    # chosen (version-1 scenes, estimated perception), what the run says where it says so
    for opts, deg in (
        (StackOptions(scene_version=2), 120.0),
        (StackOptions(), 90.0),
        (StackOptions(scene_version=2, perception="estimated"), 90.0),
        (StackOptions(behind_waypoint_deg=150.0), 150.0),
    ):
        cfgs = service_configs(methods.get("intentreact"), tmp_path / "m.irmap", 1, opts)
        assert cfgs["safety"].behind_waypoint_deg == deg, opts
    assert BenchOptions(out_dir=tmp_path).behind_waypoint_deg == 90.0  # version 1
    forget = StackOptions(escape_memory_s=0.0)
    cfgs = service_configs(methods.get("intentreact"), tmp_path / "m.irmap", 1, forget)
    assert cfgs["safety"].escape_memory_s == 0.0
    cfgs = service_configs(
        methods.get("intentreact"), tmp_path / "m.irmap", 1, StackOptions(escape_toward="open")
    )
    assert cfgs["safety"].escape_toward == "open"
    no_escape = StackOptions(escape=False)
    cfgs = service_configs(methods.get("intentreact"), tmp_path / "m.irmap", 1, no_escape)
    assert cfgs["safety"].escape_turns == 0.0


def test_version_2_goals_are_always_in_the_map(tmp_path):
    """Scene 900's first Alt Goal draw is a wall switch its teach run never images with 20 px
    (it would be in no map, unsolvable by every method); with `refuse` it is redrawn and every
    goal is a node of the map the episode is run on."""
    from evaluation.stack import map_for
    from services.sim.episodes import make_episodes
    from services.sim.geodesic import Geodesic
    from services.sim.scene import generate_scene
    from services.sim.traversal import render_traversal, unmapped_goal
    from services.sim.world import Simulator
    from shared.conventions import MIN_MASK_PIXELS

    scene = generate_scene(900, 2)
    sim, geo = Simulator(scene), Geodesic(scene)
    try:
        plain = make_episodes(900, "alt_goal", 3, geodesic=geo)
        refuse = unmapped_goal(sim)
        assert (
            refuse(plain[0]) is not None
            and scene.object_by_id(plain[0].goal_object).category == "switch"
        )
        kept = make_episodes(900, "alt_goal", 3, geodesic=geo, refuse=refuse)
        # the refusal answers as counting the goal's pixels in the whole rendered teach run
        for ep in [*plain, *kept]:
            trav = render_traversal(
                sim, ep.teach_route, look_at=ep.goal_xy, look_object=ep.goal_object
            )
            px = (trav.instances == ep.goal_object).reshape(len(trav.instances), -1).sum(1)
            assert (refuse(ep) is None) == (px.max() >= MIN_MASK_PIXELS), ep.episode_id
        # the refused draw is not among the kept ones (the same object may return with another
        # start, whose teach route does image it)
        assert not any(
            e.goal_object == plain[0].goal_object and np.allclose(e.start_pose, plain[0].start_pose)
            for e in kept
        )
        for ep in kept:
            topo = load_map(map_for(ep, sim, tmp_path))
            assert ep.goal_object in {int(i) for i in topo.node_instance}, ep.episode_id
        # episode i does not depend on how many are asked for
        first = make_episodes(900, "alt_goal", 1, geodesic=geo, refuse=refuse)[0]
        assert first.goal_object == kept[0].goal_object
        np.testing.assert_array_equal(first.start_pose, kept[0].start_pose)
    finally:
        sim.close()


def test_error_rows_carry_the_regime_and_resume(tmp_path, monkeypatch):
    """An episode that cannot run is still a row of its run's regime: resuming that run keeps
    it (it is not refused as another regime's)."""
    from evaluation.bench import _Worker
    from services.sim.episodes import EpisodeError

    class NoEpisodes(_Worker):
        def episode(self, *_a):
            raise EpisodeError("no start 5 m from any goal")

    monkeypatch.setattr("evaluation.bench._W", NoEpisodes(scene_version=2))
    opts = BenchOptions(out_dir=tmp_path, scene_version=2, path_fallback="blocked")
    row = run_job(Job("main", "intentreact", SEED, "imitate"), opts)
    assert row["error"] == "no start 5 m from any goal"
    assert (row["scene_version"], row["localize"], row["path_fallback"]) == (
        2,
        "position",
        "blocked",
    )
    results = tmp_path / "results.jsonl"
    results.write_text(json.dumps(row) + "\n")
    assert done_keys(results, opts) == {row["key"]}


def test_candidate_weights_are_run_named_and_never_mixed(worker, tmp_path, monkeypatch):
    import shutil

    from evaluation import methods
    from evaluation.stack import StackOptions, service_configs

    monkeypatch.setattr("evaluation.bench._W", worker)
    cand = tmp_path / "candidate"
    cand.mkdir()
    shutil.copyfile(methods.get("intentreact").weights_for(2), cand / "intentreact.pt")
    opts = BenchOptions(out_dir=tmp_path / "a", scene_version=2, max_steps=5, weights_dir=cand)
    row = run_job(Job("main", "intentreact", SEED, "imitate"), opts)
    assert "error" not in row, row
    assert row["weights"] == str(cand / "intentreact.pt")
    # the file is read from there: a candidate directory without it fails naming it
    empty = tmp_path / "empty"
    empty.mkdir()
    no_file = BenchOptions(out_dir=tmp_path / "b", scene_version=2, max_steps=5, weights_dir=empty)
    with pytest.raises(FileNotFoundError, match="empty/intentreact.pt"):
        run_job(Job("main", "intentreact", SEED, "imitate"), no_file)
    with pytest.raises(ValueError, match="weights_dir='/nowhere'"):
        BenchOptions(out_dir=tmp_path, weights_dir="/nowhere")
    # rows of other weights are never resumed into this run, nor these into the shipped one
    results = tmp_path / "results.jsonl"
    results.write_text(json.dumps(row) + "\n")
    assert done_keys(results, opts) == {row["key"]}
    with pytest.raises(SystemExit, match="rows of the weights .*candidate/intentreact.pt"):
        done_keys(results, BenchOptions(out_dir=tmp_path, scene_version=2))
    cfgs = service_configs(
        methods.get("intentreact"), tmp_path / "m.irmap", 1, StackOptions(weights=cand / "x.pt")
    )
    assert str(cfgs["controller"].weights) == str(cand / "x.pt")


def test_service_settings_from_the_environment_are_recorded_and_never_mixed(tmp_path, monkeypatch):
    """A variable like IR_SAFETY_W_MAX changes every episode without a flag saying so: the
    rows name it, a file made without it is not resumed with it, and the run says so first;
    a field the bench sets itself is not the environment's, and a typo is called one."""
    from evaluation.bench import _regime, environment_notes
    from evaluation.methods import get
    from evaluation.stack import StackOptions, service_configs

    opts = BenchOptions(out_dir=tmp_path, scene_version=2)
    intentreact, tango = get("intentreact"), get("tango")
    assert "env" not in _regime(opts, intentreact)
    results = tmp_path / "results.jsonl"
    results.write_text(
        json.dumps({"key": "i", "method": "intentreact", **_regime(opts, intentreact)})
    )
    monkeypatch.setenv("IR_SAFETY_W_MAX", "1.5")
    monkeypatch.setenv("IR_SAFETY_REFINE", "false")  # the bench sets it: no effect
    monkeypatch.setenv("IR_PLANNER_LOG_LEVEL", "DEBUG")  # changes no result
    monkeypatch.setenv("IR_SAFETY_WMAX", "2")  # no such setting
    cfg = service_configs(intentreact, tmp_path / "m.irmap", 3, StackOptions())["safety"]
    assert cfg.w_max == 1.5 and cfg.refine  # what the row's `env` claims is what ran
    assert _regime(opts, intentreact)["env"] == {"IR_SAFETY_W_MAX": "1.5"}
    with pytest.raises(SystemExit, match="settings none; this run's are IR_SAFETY_W_MAX=1.5"):
        done_keys(results, opts)
    notes = environment_notes([Job("main", "tango", SEED, "imitate")], opts)
    assert "bench: IR_SAFETY_W_MAX=1.5 from the environment changes every episode" in notes[0]
    assert any(
        "IR_SAFETY_WMAX names no setting of safety" in n and "IR_SAFETY_W_MAX?" in n for n in notes
    )
    assert _regime(opts, tango)["env"] == {"IR_SAFETY_W_MAX": "1.5"}  # its base turns by it too
    monkeypatch.delenv("IR_SAFETY_W_MAX")
    assert done_keys(results, opts) == {"i"}


def test_rows_driven_with_a_base_error_say_so_and_are_never_mixed(worker, tmp_path, monkeypatch):
    """A base that strays from its commands is another regime: its rows name the error, the
    episode differs from the exact base's, and neither file resumes the other."""
    monkeypatch.setattr("evaluation.bench._W", worker)
    job = Job("main", "intentreact", SEED, "imitate")
    exact = run_job(job, BenchOptions(out_dir=tmp_path, scene_version=2, max_steps=20))
    drifting = BenchOptions(out_dir=tmp_path, scene_version=2, max_steps=20, base_error=0.1)
    row = run_job(job, drifting)
    assert "base_error" not in exact and row["base_error"] == 0.1
    assert row["travelled"] != exact["travelled"]
    results = tmp_path / "results.jsonl"
    results.write_text(json.dumps(row) + "\n")
    assert done_keys(results, drifting) == {row["key"]}
    with pytest.raises(SystemExit, match="other settings: base error 0.1 \\(this run: 0.0\\); use"):
        done_keys(results, BenchOptions(out_dir=tmp_path, scene_version=2))
    with pytest.raises(ValueError, match="base_error=0.9"):
        BenchOptions(out_dir=tmp_path, base_error=0.9)


def test_another_realization_draws_other_trajectories_and_is_never_mixed(
    worker, tmp_path, monkeypatch
):
    """Realisation 1 turns each start heading by at most 0.01 deg: physically nothing, yet
    the episode's trajectory differs from realisation 0's (the closed loop is chaotic) while
    each realisation reproduces itself; rows name it and neither file resumes the other."""
    monkeypatch.setattr("evaluation.bench._W", worker)
    job = Job("main", "intentreact", SEED, "imitate")
    base = BenchOptions(out_dir=tmp_path, scene_version=2, max_steps=40)
    drawn = BenchOptions(out_dir=tmp_path, scene_version=2, max_steps=40, realization=1)
    first, again, other = run_job(job, base), run_job(job, drawn), run_job(job, drawn)
    assert "realization" not in first and again["realization"] == 1
    assert again["travelled"] != first["travelled"]
    assert abs(again["travelled"] - first["travelled"]) < 1.0  # the same episode, drawn again
    assert other == {**again, "wall_s": other["wall_s"]}
    results = tmp_path / "results.jsonl"
    results.write_text(json.dumps(again) + "\n")
    assert done_keys(results, drawn) == {again["key"]}
    with pytest.raises(SystemExit, match="other settings: realization 1 \\(this run: 0\\); use"):
        done_keys(results, base)
    for bad in (-1, 1.5):
        with pytest.raises(ValueError, match=f"realization={bad}"):
            BenchOptions(out_dir=tmp_path, realization=bad)


def test_the_methods_that_read_an_intent_are_the_ones_whose_weights_are_conditioned_on_it():
    """`Method.intent` decides which rows name the safety layer's handling of a waypoint behind
    (it acts on the intent): it must match what each network's weights read."""
    from evaluation.methods import METHODS
    from services.controller.model import load_checkpoint

    for m in METHODS.values():
        if m.controller == "network":
            conditioning = load_checkpoint(m.weights_for(2)).config.conditioning
            assert m.intent == (conditioning != "none"), (m.name, conditioning)
    assert not METHODS["tango+bev"].intent and METHODS["expert+bev"].intent
