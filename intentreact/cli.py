"""The one `intentreact` command. Each area's subcommands live in its own module and are
mounted here from a small registry; this package is the only place that sees them all."""

from __future__ import annotations

import importlib
import json
import time
from pathlib import Path

import typer

app = typer.Typer(
    help="IntentReact: intent-conditioned object-centric navigation over Zenoh.",
    no_args_is_help=True,
    add_completion=False,
)

# (subcommand, module, attribute): one line per area.
SUBAPPS: list[tuple[str, str, str]] = [
    ("map", "services.planner.cli", "map_app"),
    ("intent", "services.planner.cli", "intent_app"),
    ("sim", "services.sim.cli", "app"),
    ("train", "training.cli", "train_app"),
    ("goal", "services.planner.cli", "goal_app"),
    ("record", "recording.cli", "record_app"),
    ("teach", "recording.cli", "teach_app"),
]


# (command, module, function): single commands living in an area's cli module.
COMMANDS: list[tuple[str, str, str]] = [
    ("bench", "evaluation.cli", "bench"),
    ("demo", "evaluation.cli", "demo"),
    ("compare", "evaluation.cli", "compare"),
    ("report", "evaluation.cli", "report"),
    ("replay", "recording.cli", "replay"),
    ("teleop", "recording.cli", "teleop"),
]


# (subcommand, command, module, function): a command of one area added to another's group.
GROUP_COMMANDS: list[tuple[str, str, str, str]] = [
    ("map", "build", "evaluation.cli", "map_build"),  # both perception settings
    ("map", "show", "evaluation.cli", "map_show"),  # draws over the simulator's scene
]


_mounted = False


def build_app() -> typer.Typer:
    """The whole command with every area mounted (once)."""
    global _mounted
    if not _mounted:
        _mount()
        _mounted = True
    return app


def _mount() -> None:
    subs = {}
    for name, module, attr in SUBAPPS:
        subs[name] = getattr(importlib.import_module(module), attr)
    for group, name, module, attr in GROUP_COMMANDS:
        subs[group].command(name)(getattr(importlib.import_module(module), attr))
    for name, sub in subs.items():
        app.add_typer(sub, name=name)
    for name, module, attr in COMMANDS:
        app.command(name)(getattr(importlib.import_module(module), attr))


@app.command()
def graph(
    readme: bool = typer.Option(False, help="also write the diagram into README.md"),
) -> None:
    """Check the stack's declared dataflow (every input has a producer) and print it."""
    from intentreact.graph import stack_nodes, write_readme
    from shared.dataflow import check, render

    nodes = stack_nodes()
    diagram = render(nodes)
    typer.echo(diagram)
    problems = check(nodes)
    for p in problems:
        typer.echo(f"graph: {p}", err=True)
    if problems:
        raise typer.Exit(1)
    if readme:
        changed = write_readme(diagram)
        typer.echo(f"graph: README.md {'updated' if changed else 'already up to date'}")


@app.command()
def up(
    port: int = typer.Option(7447, help="embedded router port on 127.0.0.1"),
    sim: bool = typer.Option(True, help="also start the simulator (compose profile 'sim')"),
    no_router: bool = typer.Option(False, help="connect to a router that is already running"),
    compose: Path = typer.Option(None, help="compose file (default: the repository's)"),
    colocate: str = typer.Option(
        "", help="comma list of services to run in one process (messages between them in memory)"
    ),
) -> None:
    """Start the embedded router and every service of docker-compose.yml; a service that
    exits is restarted with backoff (1 s doubling to 30 s) while the others keep running;
    Ctrl-C stops all."""
    from shared.launcher import COMPOSE, Launcher

    launcher = Launcher(
        port=port,
        profiles=("sim",) if sim else (),
        with_router=not no_router,
        compose=compose or COMPOSE,
        colocate=tuple(n.strip() for n in colocate.split(",") if n.strip()),
    )
    launcher.start()
    raise typer.Exit(launcher.wait())


@app.command()
def credentials(
    out: Path = typer.Argument(..., help="secrets directory (keep it out of the repository)"),
    users: str = typer.Option(
        "", help="comma list (default: every service, operator, robot, offboard)"
    ),
) -> None:
    """Make (or extend) the router's users.txt and one <user>.password per identity, with
    random passwords, readable by the owner only. Run the stack with IR_SECRETS_DIR=OUT."""
    from shared import security

    names = [u.strip() for u in users.split(",") if u.strip()] or None
    try:
        table = security.make_credentials(out, names)
    except ValueError as e:
        raise typer.BadParameter(str(e)) from e
    typer.echo(
        f"credentials: {len(table)} identities in {out}/{security.USERS_FILE}: {', '.join(table)}"
    )


@app.command()
def certs(
    out: Path = typer.Argument(..., help="secrets directory (keep it out of the repository)"),
    names: str = typer.Option(
        "robot,offboard", help="comma list: one certificate each (CN = name)"
    ),
    hosts: str = typer.Option("", help="extra host names / IPs every certificate is valid for"),
) -> None:
    """A private CA and a TLS certificate per router (openssl, P-256), for the robot/offboard
    router link (docs/security.md)."""
    from shared import security

    wanted = [n.strip() for n in names.split(",") if n.strip()]
    extra = [h.strip() for h in hosts.split(",") if h.strip()]
    try:
        made = security.make_certs(out, wanted, extra)
    except (ValueError, RuntimeError) as e:
        typer.echo(f"certs: {e}", err=True)
        raise typer.Exit(1) from e
    typer.echo(f"certs: CA {out}/{security.CA_FILE}; " + ", ".join(str(p) for p in made))


@app.command()
def status(
    connect: str = typer.Option("tcp/127.0.0.1:7447", help="router endpoint"),
    robot_id: str = typer.Option("robot0"),
    fleet: bool = typer.Option(False, "--fleet", help="every robot on the router, grouped"),
    wait_s: float = typer.Option(1.5, help="seconds to listen for stats"),
) -> None:
    """List live services (liveliness tokens) with their latest stats."""
    from shared import keys
    from shared.bus import BusSettings, open_or_exit
    from shared.messages import ServiceStats

    try:
        settings = BusSettings(connect=[connect], robot_id=robot_id, connect_timeout_ms=3000)
    except ValueError as e:  # a bad IR_* setting, named by the validator
        raise SystemExit(f"bad connection settings: {e}") from e
    with open_or_exit(settings) as bus:
        if fleet:
            chan = bus.fleet_channel(keys.STATS_ALL, ServiceStats, size=256)
            tokens = bus.fleet_alive(keys.HEALTH_ALL)
        else:
            chan = bus.channel(keys.STATS_ALL, ServiceStats, size=64)
            tokens = [(robot_id, s) for s in bus.alive(keys.HEALTH_ALL)]
        alive: dict[str, set[str]] = {}
        for robot, suffix in tokens:
            alive.setdefault(robot, set()).add(suffix.split("/", 1)[1])
        latest: dict[str, dict[str, ServiceStats]] = {}
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline:
            msg = chan.recv(0.1)
            if msg is not None:
                latest.setdefault(msg.robot_id, {})[msg.service] = msg
        robots = sorted(set(alive) | set(latest)) if fleet else [robot_id]
        if not any(alive.get(r) for r in robots):
            where = "any robot" if fleet else f"robot {robot_id!r}"
            typer.echo(f"no live services for {where} at {connect}")
        for robot in robots:
            if fleet:
                typer.echo(f"robot {robot}:")
            _print_services(alive.get(robot, set()), latest.get(robot, {}), "  " if fleet else "")


def _print_services(alive: set[str], latest: dict, indent: str) -> None:
    latest = dict(latest)
    launcher = latest.pop("launcher", None)
    supervised = launcher.extra if launcher is not None else {}
    for name in sorted(alive | set(latest) | (set(supervised) - {"router"})):
        st = latest.get(name)
        state = "alive" if name in alive else "GONE"
        sup = supervised.get(name)
        restarts = f" restarts={sup['restarts']} last_exit={sup['last_exit']}" if sup else ""
        if st is None:
            typer.echo(f"{indent}{name:<11} {state:<6}{restarts} (no stats yet)")
        else:
            typer.echo(
                f"{indent}{name:<11} {state:<6}{restarts} recv={st.received} "
                f"pub={st.published} rejected={json.dumps(st.rejected)} "
                f"p50={st.latency_ms_p50:.2f}ms p99={st.latency_ms_p99:.2f}ms "
                f"{json.dumps(st.extra) if st.extra else ''}"
            )


def main() -> None:
    build_app()()


if __name__ == "__main__":
    main()
