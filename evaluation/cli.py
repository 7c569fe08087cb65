"""`intentreact bench`, `report`, `compare`, `demo` and `map show` / `map build`."""

from __future__ import annotations

from pathlib import Path

import typer

from evaluation.experiments import (
    BENCH_EPISODES,
    EXPERIMENTS,
    PAPER_EXPERIMENTS,
    jobs,
    parse_episodes,
)
from services.perception.config import GATE, REPROJECT
from services.safety.config import (
    BEHIND_WAYPOINT,
    BEHIND_WAYPOINT_DEG,
    BEHIND_WAYPOINT_DEG_BEFORE,
    ESCAPE_MEMORY_S,
    ESCAPE_TOWARD,
    PATH_FALLBACK,
    PATH_FALLBACK_BEFORE,
)
from services.sim.base_error import MAX_SIGMA
from shared.conventions import EVAL_SEED_START, parse_seeds


def bench(
    seeds: str = typer.Option(
        "100000-100035", help="scene seeds, e.g. 100000-100035 (eval >= 100000)"
    ),
    experiments: str = typer.Option(
        ",".join(PAPER_EXPERIMENTS), help="comma list of " + ", ".join(EXPERIMENTS)
    ),
    methods: str = typer.Option(
        "", help="comma list to restrict methods (default: each experiment's own)"
    ),
    out: Path = typer.Option(Path("runs/bench"), help="results.jsonl, tables.md and plots go here"),
    episodes: str = typer.Option(
        BENCH_EPISODES,
        help="episodes per scene and task: one count for every experiment (the paper: 3) or "
        "a count and per-experiment ones, e.g. 3,noise=1,ablation=1",
    ),
    workers: int = typer.Option(2, min=1, help="worker processes"),
    max_steps: int = typer.Option(300, min=1),
    trajectories: bool = typer.Option(False, help="write a top-down PNG per episode"),
    allow_train_seeds: bool = typer.Option(False, help="allow seeds < 100000 (training scenes)"),
    distributed: bool = typer.Option(False, help="through the real services over Zenoh (slow)"),
    scene_version: int = typer.Option(
        2,
        min=1,
        max=2,
        help="scene generator: 2 (HM3D-like, the paper's regime) or 1 (the first generator's "
        "committed results)",
    ),
    localize: str = typer.Option(
        "", help="GT localiser position|pose|shared (default: pose on version 1, else position)"
    ),
    perception: str = typer.Option(
        "gt",
        help="gt: the simulator's ids and pose; estimated: RGB + depth only (segmenter, RootSIFT "
        "association, essential-matrix yaw; maps built the same way)",
    ),
    place: str = typer.Option(
        "gt", help="estimated perception's localiser: gt (GT-PR, by true position) or vlad"
    ),
    association: str = typer.Option(
        "features",
        help="estimated maps' mask association: features (RootSIFT matches in both masks), "
        "depth (masks carried by the teach run's depth and poses) or truth (the teach images' "
        "true ids: a bound, like GT-PR)",
    ),
    back_views: bool = typer.Option(
        False, help="estimated maps from teach runs that also look back from every frame"
    ),
    track: str = typer.Option(
        "odometry",
        help="VLAD-PR's position (IR_PERCEPTION_TRACK): odometry (carried by the commands from "
        "one PnP fix to the next; unverified picks give way to the image nearest it), "
        "calibrated (the same, the commanded turns corrected by what the yaw fixes measured) "
        "or off (the localised image's)",
    ),
    reproject: bool = typer.Option(
        REPROJECT,
        help="VLAD-PR tracked (IR_PERCEPTION_REPROJECT): masks no feature matched take the map "
        "objects whose node points, projected from the tracked pose, land in them",
    ),
    gate: bool = typer.Option(
        GATE,
        help="VLAD-PR tracked (IR_PERCEPTION_GATE): a position fix more than 0.5 m or a yaw "
        "more than 15 deg from the carried one waits until 3 agree",
    ),
    path_fallback: str | None = typer.Option(
        None,
        help="the BEV refinement's free-path fallback toward the intent "
        "(IR_SAFETY_PATH_FALLBACK): stuck (where the robot would turn on the spot), blocked "
        "(before the side search) or off (the paper's refinement alone); default: off with "
        f"--perception estimated --place gt, {PATH_FALLBACK} with GT perception on version-2 "
        f"scenes, {PATH_FALLBACK_BEFORE} otherwise",
    ),
    trapped: str = typer.Option(
        "stop",
        help="the BEV refinement with nothing free in any direction (IR_SAFETY_TRAPPED): stop "
        "(hold still until the view changes) or turn (on the spot, toward the intent)",
    ),
    behind_waypoint: str | None = typer.Option(
        None,
        help="a waypoint behind the robot while the intent lies ahead (within "
        "--behind-waypoint-deg; IR_SAFETY_BEHIND_WAYPOINT): path (drive the free BEV path "
        "toward the intent) "
        "or rotate (turn on the spot toward the waypoint, the paper's refinement); default: "
        f"rotate with --perception estimated --place gt, {BEHIND_WAYPOINT} otherwise",
    ),
    behind_waypoint_deg: float | None = typer.Option(
        None,
        min=0.0,
        max=180.0,
        help="how far off straight ahead the intent may lie for --behind-waypoint path "
        "(IR_SAFETY_BEHIND_WAYPOINT_DEG, degrees); default: "
        f"{BEHIND_WAYPOINT_DEG:g} with GT perception on version-2 scenes, "
        f"{BEHIND_WAYPOINT_DEG_BEFORE:g} on version-1 "
        "scenes and with --perception estimated",
    ),
    escape: bool = typer.Option(
        True,
        help="the safety layer's spin escape (IR_SAFETY_ESCAPE_TURNS): after a full turn on "
        "the spot without progress, drive 1 m away (where: --escape-toward)",
    ),
    escape_toward: str = typer.Option(
        ESCAPE_TOWARD,
        help="where the spin escape heads (IR_SAFETY_ESCAPE_TOWARD): open (the most open "
        "direction in view), intent (the open direction nearest the intent) or path (along "
        "the free BEV path toward the intent)",
    ),
    escape_memory: float = typer.Option(
        ESCAPE_MEMORY_S,
        help="seconds of seen floor and obstacles the path escape plans over "
        "(IR_SAFETY_ESCAPE_MEMORY_S; 0: only what the current frame shows)",
    ),
    escape_wait: bool | None = typer.Option(
        None,
        "--escape-wait/--no-escape-wait",
        help="an escape due with nothing open in view waits for an open direction while the "
        "turn goes on (IR_SAFETY_ESCAPE_WAIT); --no-escape-wait: it gives up until the next "
        "full turn (the rows made before the wait); default: the wait with GT perception, "
        "none with --perception estimated",
    ),
    base_error: float = typer.Option(
        0.0,
        min=0.0,
        max=MAX_SIGMA,
        help="how far the simulated base strays from its commands, a relative sigma "
        "(IR_SIM_BASE_ERROR): per-episode scale and curvature errors and per-step slip, so "
        "what integrates the commands drifts as on a real base; 0: it drives them exactly",
    ),
    odometry: float | None = typer.Option(
        None,
        min=0.0,
        max=MAX_SIGMA,
        help="the simulated base publishes its odometry on base/odom with this relative "
        "error (IR_SIM_ODOMETRY), and estimated perception and the safety layer carry their "
        "poses by it instead of the commands; unset: the base publishes none",
    ),
    realization: int = typer.Option(
        0,
        min=0,
        help="0: the episodes as drawn; k >= 1: realisation k, each start heading turned by "
        "at most 0.01 deg (drawn per episode, the same for every method). The closed loop "
        "is chaotic, so every trajectory is a fresh draw: measure a setting chosen on some "
        "episodes' rows on another realisation of them",
    ),
    weights_dir: Path | None = typer.Option(
        None,
        help="read the networks' weights (the same file names) from here instead of the "
        "shipped weights/v<N>/: candidate weights, measured before they replace those",
    ),
) -> None:
    """Run the paper's experiments in lock-step, in-process; resumes an interrupted run."""
    from evaluation.bench import BenchOptions, check_runnable, run_bench

    seed_list = parse_seeds(seeds)
    if min(seed_list) < EVAL_SEED_START and not allow_train_seeds:
        raise typer.BadParameter(
            f"seed {min(seed_list)} is a training scene; evaluation seeds "
            f"start at {EVAL_SEED_START} (or pass --allow-train-seeds)",
            param_hint="--seeds",
        )
    exps = tuple(e.strip() for e in experiments.split(",") if e.strip())
    meth = tuple(m.strip() for m in methods.split(",") if m.strip()) or None
    try:
        todo = jobs(exps, seed_list, meth, parse_episodes(episodes))
    except ValueError as e:
        raise typer.BadParameter(str(e), param_hint="--episodes") from e
    if not todo:
        raise typer.BadParameter(f"no episodes: methods {meth} are in none of {exps}")
    try:
        opts = BenchOptions(
            out_dir=out,
            workers=workers,
            max_steps=max_steps,
            trajectories=trajectories,
            distributed=distributed,
            scene_version=scene_version,
            localize=localize or None,
            perception=perception,
            place=place,
            association=association,
            back_views=back_views,
            track=track,
            reproject=reproject,
            gate=gate,
            path_fallback=path_fallback,
            trapped=trapped,
            behind_waypoint=behind_waypoint,
            behind_waypoint_deg=behind_waypoint_deg,
            escape=escape,
            escape_toward=escape_toward,
            escape_memory_s=escape_memory,
            escape_wait=escape_wait,
            weights_dir=weights_dir,
            base_error=base_error,
            odometry=odometry,
            realization=realization,
        )
        check_runnable(todo, opts)  # before anything runs
    except ValueError as e:
        raise typer.BadParameter(str(e)) from e
    results = run_bench(todo, opts)
    from evaluation import report

    report.write_report(report.load_rows(results), out, experiments=exps)
    typer.echo((out / "tables.md").read_text())


def demo(
    seed: int = typer.Option(100008, help="scene seed (>= 100000: never trained on)"),
    offset: float = typer.Option(180.0, help="initial heading offset from the route, degrees"),
    out: Path = typer.Option(Path("runs/demo"), help="result.json, trajectory.png, run.gif"),
    timeout_s: float = typer.Option(240.0, help="give up after this many seconds of driving"),
    method: str = typer.Option(
        "intentreact", help="intentreact (intent + BEV), +intent (no BEV), objectreact"
    ),
    scene_version: int = typer.Option(
        2, min=1, max=2, help="scene generator: 2 (HM3D-like, the shipped weights v2/) or 1"
    ),
) -> None:
    """The main job: one real-time Opposite episode through router + services + simulator."""
    from evaluation.demo import run_demo

    result = run_demo(seed, offset, out, timeout_s, method, scene_version)
    raise typer.Exit(0 if result["steps"] > 0 else 1)


def map_show(
    map_path: Path = typer.Argument(..., help="map file"),
    output: Path = typer.Option(Path("map.png"), "-o", "--output", help="PNG to write"),
    scene: bool = typer.Option(True, help="draw the scene walls (rebuilt from the map's seed)"),
    scene_version: int | None = typer.Option(
        None,
        min=1,
        max=2,
        help="the generator of the map's scene (default: the one the map records; 2 for a "
        "map that records none)",
    ),
) -> None:
    """Draw the graph over a top-down view."""
    from evaluation.mapview import draw_map
    from shared.mapfile import load_map
    from shared.topomap import MapError

    try:
        topo = load_map(map_path)
    except MapError as e:
        raise SystemExit(str(e)) from e
    version = scene_version or topo.scene_version
    if scene and not version:
        version = 2
        typer.echo(
            f"{map_path} does not record its scene's generator: drawing version-2 walls "
            "(--scene-version 1 for the first generator's)"
        )
    typer.echo(f"wrote {draw_map(topo, output, with_scene=scene, scene_version=version)}")


def map_build(
    traversal: Path = typer.Argument(..., help="teach traversal .npz (shared/traversal.py)"),
    output: Path = typer.Option(..., "-o", "--output", help="map file to write"),
    min_mask_pixels: int = typer.Option(20, help="drop instances smaller than this"),
    perception: str = typer.Option(
        "gt",
        help="gt: the traversal's instance ids; estimated: segmenter masks + RootSIFT association",
    ),
    model: Path = typer.Option(
        Path("weights/seg/segmenter.onnx"), help="segmenter (--perception estimated)"
    ),
    association: str = typer.Option(
        "features",
        help="--perception estimated: features (RootSIFT matches in both masks) or depth (masks "
        "carried between images by the teach run's depth and poses)",
    ),
) -> None:
    """Build the object topological map of a teach run."""
    import time

    from services.planner.builder import build_map
    from shared.mapfile import save_map
    from shared.topomap import MapError
    from shared.traversal import TraversalError, load_traversal

    if perception not in ("gt", "estimated"):
        raise typer.BadParameter(f"--perception {perception!r}: gt or estimated")
    if association not in ("features", "depth"):
        raise typer.BadParameter(
            f"--association {association!r}: features or depth", param_hint="--association"
        )
    try:
        tr = load_traversal(traversal)
        t0 = time.perf_counter()
        if perception == "gt":
            topo = build_map(tr, min_mask_pixels=min_mask_pixels, source=str(traversal))
        else:
            from evaluation.estimated_map import build_estimated_map
            from services.perception.estimated.segmentation import Segmenter

            try:
                segmenter = Segmenter(model)
            except FileNotFoundError as e:
                raise SystemExit(str(e)) from e
            topo, _assoc = build_estimated_map(
                tr, segmenter, source=str(traversal), association=association
            )
        dt = time.perf_counter() - t0
    except (TraversalError, MapError) as e:
        raise SystemExit(str(e)) from e
    save_map(topo, output)
    if perception == "estimated":
        from services.perception.estimated.mapfeatures import image_features, save_map_features

        feats = image_features(tr.rgb)
        typer.echo(f"wrote {save_map_features(feats, output)} (the images' features)")
    zero = int((topo.edge_weight == 0).sum())
    typer.echo(
        f"map {output} ({perception}{', ' + association if perception == 'estimated' else ''}): {topo.num_nodes} nodes, {topo.edge_src.size - zero} "
        f"intra-image + {zero} same-object edges, {topo.num_images} images, "
        f"built in {dt * 1e3:.0f} ms ({dt * 1e3 / max(topo.num_images, 1):.2f} ms/frame)"
    )


def report(
    results: list[Path] = typer.Argument(
        ...,
        help="results.jsonl files of `intentreact bench`; a later file's row of the same "
        "episode and setting replaces an earlier one's",
    ),
    out: Path = typer.Option(
        Path("runs/report"), help="tables.md and the plots their rows allow go here"
    ),
) -> None:
    """Tables (with intervals and paired differences) and plots from one or more results
    files, as `intentreact bench` writes them after a run: e.g. GT-PR rows of one run beside
    the VLAD-PR rows of another."""
    from evaluation import report as rep

    try:
        rows = [r for path in results for r in rep.load_rows(path)]
    except FileNotFoundError as e:
        raise typer.BadParameter(str(e), param_hint="RESULTS") from e
    rows = rep.merge_rows(rows)
    if not rows:
        raise typer.BadParameter(f"no result rows in {', '.join(map(str, results))}")
    for path in rep.write_report(rows, out):
        typer.echo(f"wrote {path}")
    typer.echo((out / "tables.md").read_text())


def compare(
    a: Path = typer.Argument(..., help="results.jsonl of the candidate (A)"),
    b: Path = typer.Argument(..., help="results.jsonl it is compared with (B)"),
    method: str = typer.Option(
        "", help="the method's rows to compare (needed when a file has several)"
    ),
    method_b: str = typer.Option(
        "", help="B's method when it differs from A's (default: --method)"
    ),
    by: str = typer.Option("task", help="group by this row field: task, experiment, scene_seed"),
) -> None:
    """A minus B, paired over the episodes both files ran: SR and SPL with 95 % intervals,
    episodes gained and lost, per group and over all."""
    from evaluation.compare import compare as paired
    from evaluation.compare import read_rows, settings_differences, table

    try:
        rows_a = read_rows(a, method or None)
        rows_b = read_rows(b, (method_b or method) or None)
        entries = paired(rows_a, rows_b, by)
    except ValueError as e:
        raise typer.BadParameter(str(e)) from e
    typer.echo(f"A = {a} ({rows_a[0].get('method')}), B = {b} ({rows_b[0].get('method')})")
    for line in settings_differences(rows_a, rows_b):
        typer.echo(f"made differently: {line}")
    typer.echo(table(entries, by))
