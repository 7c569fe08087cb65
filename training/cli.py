"""`intentreact train ...`: generate training data from the simulator and train the networks."""

from __future__ import annotations

import json
from pathlib import Path

import typer

train_app = typer.Typer(
    help="Controller training: simulator data and staged training.",
    no_args_is_help=True,
    add_completion=False,
)
app = train_app  # docs/architecture.md names a service's CLI `app`; the lead mounts it as `train`


@train_app.command("data")
def data_cmd(
    seeds: str = typer.Option("0-159", help="scene seeds, e.g. '0-159' or '0-9,20' (all < 100000)"),
    out: Path = typer.Option(
        Path("data/train"), "-o", "--out", help="directory for the .npz shards"
    ),
    routes: int = typer.Option(2, help="teach routes (maps) per scene"),
    states: int = typer.Option(100, help="sampled robot states per route"),
    workers: int = typer.Option(2, help="worker processes"),
) -> None:
    """Write one shard per scene; existing shards are kept, so a rerun resumes."""
    from shared.conventions import training_seeds
    from training.data import DataConfig, generate

    try:
        seed_list = training_seeds(seeds)
    except ValueError as e:
        raise typer.BadParameter(str(e), param_hint="--seeds") from e
    report = generate(
        seed_list, out, DataConfig(routes_per_scene=routes, states_per_route=states), workers
    )
    (out / "data_report.json").write_text(
        json.dumps({"seeds": seeds, "routes": routes, "states": states, **report}, indent=1)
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
