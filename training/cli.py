"""`intentreact train ...`: generate training data from the simulator and train the networks."""

from __future__ import annotations

import json
from pathlib import Path

import typer

train_app = typer.Typer(
    help="Training: simulator data, the staged controller networks, the segmenter.",
    no_args_is_help=True,
    add_completion=False,
)
app = train_app  # docs/architecture.md names a service's CLI `app`; the lead mounts it as `train`


def _seeds(spec: str, hint: str) -> list[int]:
    from shared.conventions import training_seeds

    try:
        return training_seeds(spec)
    except ValueError as e:
        raise typer.BadParameter(str(e), param_hint=hint) from e


def _task_tuple(spec: str | None) -> tuple[str, ...] | None:
    """'a,b' -> ('a', 'b'); None stays None (the config's own)."""
    return tuple(t.strip() for t in spec.split(",") if t.strip()) if spec else None


def _data_overrides(
    routes: int | None,
    states: int | None,
    tasks: str | None,
    localize: str | None,
    mix: str | None,
) -> dict:
    """DataConfig fields the command line names (the rest keep their defaults)."""
    from training.data import parse_mix

    given = {
        "routes_per_scene": routes,
        "states_per_route": states,
        "tasks": _task_tuple(tasks),
        "localize": localize,
        "state_mix": parse_mix(mix) if mix else None,
    }
    return {k: v for k, v in given.items() if v is not None}


SCENE_VERSION_HELP = "scene generator version (1: the shipped data; 2: HM3D-like scenes)"
TASKS_HELP = "teach-route tasks, from imitate,alt_goal,shortcut,reverse (v1: imitate; v2: all)"
LOCALIZE_HELP = "GT localiser: position | pose | shared (v1: pose; v2: position)"
MIX_HELP = "state mix, e.g. route=0.5,doorway=0.2,near_wall=0.15,facing_away=0.15 (v1: route=1)"


@train_app.command("data")
def data_cmd(
    seeds: str = typer.Option("0-159", help="scene seeds, e.g. '0-159' or '0-9,20' (all < 100000)"),
    out: Path = typer.Option(
        Path("data/train"), "-o", "--out", help="directory for the .npz shards"
    ),
    scene_version: int = typer.Option(1, help=SCENE_VERSION_HELP),
    routes: int | None = typer.Option(None, help="teach routes per scene and task (v1: 2, v2: 1)"),
    states: int | None = typer.Option(None, help="sampled states per route (v1: 100, v2: 60)"),
    tasks: str | None = typer.Option(None, help=TASKS_HELP),
    localize: str | None = typer.Option(None, help=LOCALIZE_HELP),
    mix: str | None = typer.Option(None, help=MIX_HELP),
    workers: int = typer.Option(2, help="worker processes"),
) -> None:
    """Write one shard per scene; existing shards are kept, so a rerun resumes."""
    from dataclasses import asdict

    from training.data import data_config, generate

    seed_list = _seeds(seeds, "--seeds")
    try:
        cfg = data_config(scene_version, **_data_overrides(routes, states, tasks, localize, mix))
    except ValueError as e:
        raise typer.BadParameter(str(e)) from e
    try:
        report = generate(seed_list, out, cfg, workers)
    except ValueError as e:  # the directory holds shards of another config
        raise typer.BadParameter(str(e), param_hint="--out") from e
    (out / "data_report.json").write_text(
        json.dumps(
            {
                "seeds": seeds,
                "routes": cfg.routes_per_scene,
                "states": cfg.states_per_route,
                "config": asdict(cfg),
                **report,
            },
            indent=1,
        )
    )
    typer.echo(json.dumps(report))
    if report["failed"]:
        typer.echo(
            f"{len(report['failed'])} scenes failed (see data_report.json); the rest is usable",
            err=True,
        )


@train_app.command("run")
def run_cmd(
    config: str = typer.Option(
        "full", help="training config: 'tiny' (CI, synthetic) or 'full' (shipped weights)"
    ),
    data_dir: str | None = typer.Option(None, help="shard directory (overrides the config's)"),
    out_dir: str | None = typer.Option(None, help="where checkpoints, curves and the summary go"),
    threads: int | None = typer.Option(None, help="torch threads"),
) -> None:
    """Base (ObjectReact) -> FiLM only (base frozen) -> joint, then the ablations."""
    from training.train import get_config, run

    try:
        cfg = get_config(config, data_dir=data_dir, out_dir=out_dir, threads=threads)
    except ValueError as e:
        raise typer.BadParameter(str(e), param_hint="--config") from e
    summary = run(cfg)
    if cfg.data_dir is not None:  # real data: document how these weights were made
        from training.report import write_readme

        typer.echo(f"wrote {write_readme(cfg.out_dir, cfg.data_dir)}")
    typer.echo(json.dumps(summary["results"], indent=1))


@train_app.command("dagger")
def dagger_cmd(
    config: str = typer.Option("full", help="DAgger config: 'tiny' (smoke, < 1 min) or 'full'"),
    seeds: str | None = typer.Option(None, help="training scenes (round-0 data and rollouts)"),
    val_seeds: str | None = typer.Option(None, help="validation scenes, disjoint from --seeds"),
    rounds: int | None = typer.Option(None, help="DAgger rounds after round 0 (>= 1)"),
    data_dir: str | None = typer.Option(None, help="round-0 shards; on-policy shards go here too"),
    out_dir: str | None = typer.Option(None, help="checkpoints per round, record and SR plot"),
    round0_dir: str | None = typer.Option(
        None, help="round-0 checkpoints (a `train run` out_dir); default: trained in out_dir/round0"
    ),
    rollout_scenes: int | None = typer.Option(None, help="training scenes rolled out per round"),
    rollout_tasks: str | None = typer.Option(
        None, help="comma list of tasks rolled out per scene (full: imitate,reverse,opposite)"
    ),
    finetune_steps: int | None = typer.Option(None, help="fine-tuning steps per round"),
    max_steps: int | None = typer.Option(None, help="episode step limit"),
    scene_version: int | None = typer.Option(None, help=SCENE_VERSION_HELP + " (default 2)"),
    routes: int | None = typer.Option(None, help="round-0 teach routes per scene and task"),
    states: int | None = typer.Option(None, help="round-0 sampled states per route"),
    tasks: str | None = typer.Option(None, help=TASKS_HELP),
    localize: str | None = typer.Option(None, help=LOCALIZE_HELP),
    mix: str | None = typer.Option(None, help=MIX_HELP),
    workers: int | None = typer.Option(None, help="worker processes (data and rollouts)"),
) -> None:
    """Round 0 (expert data + staged training, when missing), R rounds of on-policy
    aggregation with the safety layer, then the baseline and ablations on the same data."""
    from dataclasses import replace

    from training.dagger import get_config, run, sr_text

    _seeds(seeds or "0", "--seeds")
    _seeds(val_seeds or "0", "--val-seeds")
    try:
        cfg = get_config(
            config,
            seeds=seeds,
            val_seeds=val_seeds,
            rounds=rounds,
            data_dir=data_dir,
            out_dir=out_dir,
            round0_dir=round0_dir,
            rollout_scenes=rollout_scenes,
            rollout_tasks=_task_tuple(rollout_tasks),
            finetune_steps=finetune_steps,
            max_steps=max_steps,
            workers=workers,
        )
        from training.data import data_config

        d = cfg.data
        if scene_version is not None and scene_version != d.scene_version:
            d = data_config(scene_version)
        d = replace(d, **_data_overrides(routes, states, tasks, localize, mix))
        cfg = replace(cfg, data=d)
    except ValueError as e:
        raise typer.BadParameter(str(e)) from e
    record = run(cfg)
    typer.echo(sr_text(record))
    typer.echo(f"record: {Path(cfg.out_dir) / 'dagger_record.json'}")


@train_app.command("rollouts")
def rollouts_cmd(
    start: Path = typer.Option(..., "--from", help="the controller's checkpoint to roll out"),
    seeds: str = typer.Option("0-39", help="training scenes (all < 100000)"),
    out_dir: Path = typer.Option(Path("data/onpolicy_estimated"), help="shard directory"),
    perception: str = typer.Option("estimated", help="gt | estimated (no ids, no pose)"),
    place: str = typer.Option("gt", help="estimated perception's localiser: gt | vlad"),
    tasks: str = typer.Option("imitate,alt_goal,shortcut,reverse", help="tasks per scene"),
    prefix: str = typer.Option("est", help="shard names: <prefix>-scene<seed>.npz"),
    keep_every: int = typer.Option(2, min=1, help="keep every k-th visited state"),
    workers: int = typer.Option(2, min=1, help="worker processes"),
) -> None:
    """On-policy states of one controller with the safety layer on training scenes, labelled
    by the geodesic expert; fine-tune on them with `train finetune --pattern '<prefix>-*.npz'`."""
    from training.dagger import collect

    if not start.is_file():
        raise typer.BadParameter(f"no checkpoint at {start}", param_hint="--from")
    seed_list = _seeds(seeds, "--seeds")
    try:
        res = collect(
            start,
            seed_list,
            out_dir,
            tasks=_task_tuple(tasks) or (),
            perception=perception,
            place=place,
            prefix=prefix,
            workers=workers,
            keep_every=keep_every,
        )
    except ValueError as e:
        raise typer.BadParameter(str(e)) from e
    typer.echo(
        f"{res['episodes']} episodes, SR {res['sr']:.3f}, {res['states']} states in "
        f"{res['seconds']:.0f} s -> {out_dir}/{prefix}-scene*.npz"
    )


@train_app.command("finetune")
def finetune_cmd(
    start: Path = typer.Option(..., "--from", help="checkpoint to start from"),
    out: Path = typer.Option(..., "-o", "--out", help="checkpoint file to write"),
    data_dir: str = typer.Option("data/train_v2", help="shard directory"),
    pattern: str = typer.Option("scene*.npz", help="shards to train on (scene*: the teach data)"),
    steps: int = typer.Option(600, min=1, help="training steps (batch and lr of the full config)"),
    intent_noise: float = typer.Option(
        30.0, min=0.0, max=180.0, help="turn intents by up to +-this many degrees"
    ),
    noise_share: float = typer.Option(0.5, min=0.0, max=1.0, help="share of each batch turned"),
    threads: int = typer.Option(1, min=1, help="torch threads (the shipped file: 1)"),
) -> None:
    """Every parameter of a checkpoint, trained further on expert data with noisy intents."""
    import torch

    from training.dagger import finetune
    from training.dataset import load_dir
    from training.train import get_config

    if not start.is_file():
        raise typer.BadParameter(f"no checkpoint at {start}", param_hint="--from")
    if out.resolve() == start.resolve():
        raise typer.BadParameter("write to another file than --from", param_hint="--out")
    noise = {"intent_noise_deg": intent_noise, "intent_noise_share": noise_share}
    paths = {"data_dir": data_dir, "data_pattern": pattern}
    cfg = get_config("full", **paths, threads=threads, eval_every=100, **noise)
    torch.set_num_threads(threads)
    try:
        samples = load_dir(data_dir, pattern)
    except (FileNotFoundError, ValueError) as e:
        raise typer.BadParameter(str(e), param_hint="--data-dir") from e
    made = {"from": str(start), "data_dir": data_dir, "pattern": pattern, "samples": len(samples)}
    made |= {"steps": steps, "intent_noise_deg": intent_noise, "noise_share": noise_share}
    out.parent.mkdir(parents=True, exist_ok=True)
    label = f"finetune-noise{intent_noise:g}"
    result = finetune(start, samples, steps, cfg.joint_lr, cfg, out, label, None, "finetune", made)
    typer.echo(json.dumps({**made, **result}, indent=1))
    typer.echo(f"wrote {out}")


@train_app.command("seg")
def seg_cmd(
    config: str = typer.Option("full", help="segmentation config: 'tiny' (CI, seconds) or 'full'"),
    out: str | None = typer.Option(None, "-o", "--out", help="where the ONNX file and record go"),
    train_seeds: str | None = typer.Option(None, help="version-2 training scenes, e.g. '0-127'"),
    val_seeds: str | None = typer.Option(None, help="validation scenes, disjoint from training"),
    steps: int | None = typer.Option(None, help="training steps of the half-resolution trunk"),
    refine_steps: int | None = typer.Option(None, help="training steps of the refinement"),
    init_from: str | None = typer.Option(
        None, help="a trained trunk (segmenter.pt): train only the refinement on top of it"
    ),
    threads: int | None = typer.Option(None, help="torch threads"),
) -> None:
    """Class-agnostic instance segmentation (estimated perception): render version-2 scenes at
    both camera heights, train the U-Net trunk and its full-resolution refinement, export it
    to ONNX with its training record."""
    from training.segmentation import RECORD_FILE, get_config, run

    try:
        cfg = get_config(
            config,
            out_dir=out,
            train_seeds=train_seeds,
            val_seeds=val_seeds,
            steps=steps,
            refine_steps=refine_steps,
            init_from=init_from,
            threads=threads,
        )
    except ValueError as e:
        raise typer.BadParameter(str(e), param_hint="--config") from e
    if init_from and not Path(init_from).is_file():
        raise typer.BadParameter(
            f"{init_from!r}: no such trunk checkpoint", param_hint="--init-from"
        )
    record = run(cfg)
    typer.echo(json.dumps(record["val_metrics"], indent=1))
    typer.echo(f"record: {Path(cfg.out_dir) / RECORD_FILE}")


@train_app.command("vlad")
def vlad_cmd(
    seeds: str = typer.Option("0-39", help="version-2 training scenes (< 100000)"),
    k: int = typer.Option(64, help="visual words"),
    out: str = typer.Option("weights/vlad", "-o", "--out", help="where the vocabulary goes"),
) -> None:
    """The VLAD place-recognition vocabulary: k-means over RootSIFT of training teach runs."""
    from training.vlad import RECORD_FILE, run

    try:
        meta = run(seeds, k, out)
    except ValueError as e:
        raise typer.BadParameter(str(e)) from e
    typer.echo(json.dumps(meta, indent=1))
    typer.echo(f"record: {Path(out) / RECORD_FILE}")
