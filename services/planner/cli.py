"""CLI of the planner area: `map_app` (the map group; `map build` and `map show` join it from
evaluation.cli, which sees both perception settings), `intent_app` (intent use / set / say)
and `goal_app` (goal set), mounted by intentreact/cli.py."""

from __future__ import annotations

import time
from pathlib import Path

import typer

map_app = typer.Typer(
    help="Object topological maps: build from a teach traversal, draw.", no_args_is_help=True
)
intent_app = typer.Typer(
    help="Intent sources: select one, set the operator's, speak a route.", no_args_is_help=True
)

goal_app = typer.Typer(
    help="Navigation goal: the object the planner plans to.", no_args_is_help=True
)


@goal_app.callback()
def _goal_group() -> None:
    """Navigation goal (a group so `goal set` reads as it is documented)."""


@map_app.callback()
def _map_group() -> None:
    """Object topological maps (its commands live in evaluation.cli)."""


app = map_app  # the conventional name (docs/architecture.md); intent_app is the second one

ConnectOpt = typer.Option("tcp/127.0.0.1:7447", help="router endpoint")
RobotOpt = typer.Option("robot0", help="robot id (key prefix)")


def _bus(connect: str, robot_id: str):
    from shared.bus import BusSettings, open_or_exit

    try:
        settings = BusSettings(connect=[connect], robot_id=robot_id, connect_timeout_ms=3000)
    except ValueError as e:  # a bad IR_* setting, named by the validator
        raise SystemExit(f"bad connection settings: {e}") from e
    return open_or_exit(settings)


@intent_app.command("use")
def intent_use(
    source: str = typer.Argument(..., help="planner | goal | operator | none | a custom source"),
    connect: str = ConnectOpt,
    robot_id: str = RobotOpt,
) -> None:
    """Select the intent source the controller follows."""
    from services.planner.intents import select
    from shared import keys

    try:
        msg = select(source, robot_id)
    except ValueError as e:
        raise SystemExit(str(e)) from e
    with _bus(connect, robot_id) as bus:
        bus.publish(keys.INTENT_SELECT, msg)
    typer.echo(f"intent source -> {source}")


@intent_app.command("set")
def intent_set(
    deg: float = typer.Option(..., "--deg", help="angle in degrees, + = left (CCW)"),
    frame: str = typer.Option("robot", help="robot (relative) or world (heading)"),
    ttl: float = typer.Option(5.0, help="seconds the intent stays valid"),
    select_operator: bool = typer.Option(False, "--select", help="also select the operator source"),
    connect: str = ConnectOpt,
    robot_id: str = RobotOpt,
) -> None:
    """Publish one operator intent."""
    from services.planner.intents import operator_intent, select
    from shared import keys

    try:
        msg = operator_intent(deg, frame, ttl, robot_id)
    except ValueError as e:
        raise SystemExit(str(e)) from e
    with _bus(connect, robot_id) as bus:
        if select_operator:
            bus.publish(keys.INTENT_SELECT, select("operator", robot_id))
        bus.publish(keys.intent("operator"), msg)
    typer.echo(f"operator intent {deg:g} deg ({frame} frame, ttl {ttl:g} s)")


@intent_app.command("say")
def intent_say(
    text: str = typer.Argument(..., help='e.g. "go straight, then turn right at the end"'),
    rate_hz: float = typer.Option(10.0, help="intent publish rate"),
    straight_s: float = typer.Option(3.0, help="duration of a straight step without 'for ...'"),
    dry_run: bool = typer.Option(False, help="print the parsed steps and exit"),
    connect: str = ConnectOpt,
    robot_id: str = RobotOpt,
) -> None:
    """Speak a route: publishes operator intents step by step (selects `operator`). The pose
    comes from perception/objects; see services/planner/say.py for the grammar."""
    from services.planner.intents import select
    from services.planner.say import SayError, SayRunner, parse
    from shared import keys
    from shared.geometry import unit
    from shared.messages import Intent, PerceptionObjects

    try:
        steps = parse(text)
    except SayError as e:
        raise SystemExit(str(e)) from e
    for i, s in enumerate(steps):
        typer.echo(f"step {i + 1}: {s.describe()}")
    if dry_run:
        return
    runner = SayRunner(steps, straight_s=straight_s)
    with _bus(connect, robot_id) as bus:
        poses = bus.channel(keys.OBJECTS, PerceptionObjects)
        bus.publish(keys.INTENT_SELECT, select("operator", robot_id))
        pose, index = None, -1
        while True:
            msg = poses.recv(1.0 / rate_hz)
            pose = msg.pose if msg is not None else pose
            if pose is None:
                continue  # the runner needs the heading at the start of each step
            angle = runner.update(time.time(), pose)
            if angle is None:
                break
            if runner.index != index:
                index = runner.index
                typer.echo(f"-> step {index + 1}: {steps[index].describe()}")
            bus.publish(
                keys.intent("operator"),
                Intent(
                    robot_id=robot_id,
                    source="operator",
                    angle=angle,
                    ttl_s=3.0 / rate_hz,
                    vector=unit(angle),
                ),
            )
    typer.echo("done")


def resolve_goal(topo, object_id: int | None, category: str | None) -> int:
    """The goal object of the map: `object_id` checked against it, or the object of
    `category`. Raises ValueError with what the map offers."""
    from shared.conventions import FIRST_OBJECT_ID

    objects = sorted({int(i) for i in topo.node_instance.tolist() if i >= FIRST_OBJECT_ID})
    shown = ", ".join(map(str, objects[:30])) + (" ..." if len(objects) > 30 else "")
    if category is not None:
        if not topo.categories:  # e.g. a real camera's teach run: no classifier named them
            raise ValueError(
                f"map {topo.source or '?'} records no object categories, so --category "
                f"{category!r} cannot be resolved; use --object ID (objects in the map: {shown})"
            )
        hits = sorted(i for i in objects if topo.categories.get(i) == category)
        if len(hits) == 1:
            return hits[0]
        if hits:
            raise ValueError(
                f"{len(hits)} objects of category {category!r} in map {topo.source or '?'}: "
                f"{hits}; choose one with --object ID"
            )
        names = sorted({topo.categories[i] for i in objects if i in topo.categories})
        raise ValueError(
            f"no object of category {category!r} in map {topo.source or '?'}; "
            f"categories there: {', '.join(names)}"
        )
    if object_id not in objects:
        raise ValueError(
            f"object {object_id} is not in map {topo.source or '?'} (objects: {shown})"
        )
    return int(object_id)


@goal_app.command("set")
def goal_set(
    object_id: int = typer.Option(None, "--object", help="goal object (instance id in the map)"),
    category: str = typer.Option(None, "--category", help="goal by category name"),
    map_path: Path = typer.Option(
        None, "--map", help="map to plan on (sent with the goal; checks the object is in it)"
    ),
    connect: str = ConnectOpt,
    robot_id: str = RobotOpt,
) -> None:
    """Publish a Goal on the `goal` key: the planner (and perception) switch to it live."""
    from shared import keys
    from shared.mapfile import load_map
    from shared.messages import Goal
    from shared.topomap import MapError

    if (object_id is None) == (category is None):
        raise SystemExit("goal set: give exactly one of --object ID or --category NAME")
    if map_path is not None:
        try:
            goal = resolve_goal(load_map(map_path), object_id, category)
        except (MapError, ValueError) as e:
            raise SystemExit(f"goal set: {e}") from e
    elif category is not None:
        raise SystemExit("goal set: --category needs --map MAP (categories are the map's)")
    else:
        goal = object_id
    msg = Goal(object_id=goal, map_path=str(map_path.resolve()) if map_path else None)
    with _bus(connect, robot_id) as bus:
        bus.publish(keys.GOAL, msg)
    typer.echo(f"goal -> object {goal}" + (f" on {map_path}" if map_path else ""))
