"""`intentreact sim ...`: top-down scene views, teach-run traversal files, episode resets."""

from __future__ import annotations

from pathlib import Path

import typer

from services.sim.episodes import TASKS, EpisodeError, make_episodes

app = typer.Typer(
    help="Simulator: procedural apartments, teach runs, episodes.", no_args_is_help=True
)


def _episodes(seed: int, tasks: list[str], n: int, version: int = 1) -> list:
    from services.sim.geodesic import Geodesic
    from services.sim.scene import generate_scene

    geo = Geodesic(generate_scene(seed, version))
    out = []
    for task in tasks:
        try:
            out += make_episodes(seed, task, n, geo)
        except EpisodeError as e:
            typer.echo(f"warning: {e}", err=True)
    return out


@app.command()
def view(
    seed: int = typer.Option(..., "--seed", help="scene seed"),
    output: Path = typer.Option(Path("scene.png"), "-o", "--output", help="PNG to write"),
    episodes: int = typer.Option(1, help="episodes per task drawn (0: the bare scene)"),
    version: int = typer.Option(2, "--version", help="scene generator version (1 or 2)"),
) -> None:
    """Top-down PNG: walls, doors, objects with ids, the teach route, start and goal of each task."""
    from services.sim.scene import generate_scene
    from services.sim.view import draw_scene

    eps = _episodes(seed, list(TASKS), episodes, version) if episodes > 0 else []
    path = draw_scene(generate_scene(seed, version), eps, output)
    typer.echo(f"wrote {path}")


def _seed_range(text: str) -> list[int]:
    """ "100000-100015" -> [100000, ..., 100015]; "3,5,8" -> [3, 5, 8]."""
    try:
        if "-" in text:
            lo, hi = (int(v) for v in text.split("-", 1))
            return list(range(lo, hi + 1))
        return [int(v) for v in text.split(",")]
    except ValueError as e:
        raise typer.BadParameter(f"--seeds {text!r}: use A-B or A,B,C with integer seeds") from e


@app.command()
def sheet(
    seeds: str = typer.Option("100000-100015", help="seed range A-B (inclusive) or list A,B,C"),
    version: int = typer.Option(2, "--version", help="scene generator version (1 or 2)"),
    output: Path = typer.Option(Path("scenes.png"), "-o", "--output", help="PNG to write"),
    columns: int = typer.Option(4, min=1, help="scenes per row"),
) -> None:
    """Contact sheet: many scenes top-down on one PNG, titled with seed and template."""
    from services.sim.scene import generate_scene
    from services.sim.view import draw_sheet

    path = draw_sheet([generate_scene(s, version) for s in _seed_range(seeds)], output, columns)
    typer.echo(f"wrote {path}")


@app.command()
def teach(
    seed: int = typer.Option(..., "--seed", help="scene seed"),
    task: str = typer.Option("imitate", help=f"one of {', '.join(TASKS)}"),
    index: int = typer.Option(0, help="episode index"),
    output: Path = typer.Option(
        Path("teach.npz"), "-o", "--output", help="traversal .npz to write"
    ),
    version: int = typer.Option(2, "--version", help="scene generator version (1 or 2)"),
) -> None:
    """Render the episode's teach route at the mapping camera height into a traversal file."""
    from services.sim.geodesic import Geodesic
    from services.sim.scene import generate_scene
    from services.sim.traversal import render_traversal
    from services.sim.world import Simulator
    from shared.traversal import save_traversal

    if task not in TASKS:
        raise typer.BadParameter(f"task {task!r} unknown; choose one of {TASKS}")
    scene = generate_scene(seed, version)
    ep = make_episodes(seed, task, index + 1, Geodesic(scene))[index]
    sim = Simulator(scene)
    path = save_traversal(
        output,
        render_traversal(sim, ep.teach_route, look_at=ep.goal_xy, look_object=ep.goal_object),
    )
    sim.close()
    typer.echo(
        f"wrote {path}: episode {ep.episode_id}, goal object {ep.goal_object}, l = {ep.shortest_path_length:.2f} m"
    )


@app.command()
def reset(
    seed: int = typer.Option(..., "--seed"),
    task: str = typer.Option("imitate"),
    index: int = typer.Option(0),
    connect: str = typer.Option("tcp/127.0.0.1:7447", help="router endpoint"),
    robot_id: str = typer.Option("robot0"),
) -> None:
    """Ask a running sim service to start episode (seed, task, index)."""
    from shared import keys
    from shared.bus import Bus, BusSettings
    from shared.messages import SimReset

    with Bus(BusSettings(connect=[connect], robot_id=robot_id)) as bus:
        bus.publish(
            keys.SIM_RESET,
            SimReset(robot_id=robot_id, scene_seed=seed, task=task, episode_index=index),
        )
    typer.echo(f"sent reset seed={seed} task={task} index={index}")
