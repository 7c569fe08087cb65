"""CLI of the recording tools, mounted by intentreact/cli.py: `record` (a group: record to a
file, `record info`), `replay`, `teach record`, `teleop`."""

from __future__ import annotations

from pathlib import Path

import typer

record_app = typer.Typer(
    help="Record every message under the robot's prefix into an MCAP file.",
    invoke_without_command=True,
)
teach_app = typer.Typer(help="Teach run on a real robot: record a traversal.", no_args_is_help=True)

# Unset: the bus settings of the environment (IR_CONNECT, IR_ROBOT_ID), as the services read.
ConnectOpt = typer.Option(None, help="router endpoint (default: IR_CONNECT or tcp/127.0.0.1:7447)")
RobotOpt = typer.Option(None, help="robot id, the key prefix (default: IR_ROBOT_ID or robot0)")


def stop_on_signals():
    """A threading.Event set by Ctrl-C or SIGTERM (the tools' one way to end cleanly)."""
    import signal
    import threading

    stop = threading.Event()
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.set())
    return stop


def bus_for(connect: str | None, robot_id: str | None):
    """A bus from the environment's settings with the command line's overrides."""
    from shared.bus import BusSettings, open_or_exit

    over: dict = {"connect_timeout_ms": 3000}
    if connect:
        over["connect"] = [connect]
    if robot_id:
        over["robot_id"] = robot_id
    try:
        settings = BusSettings(**over)
    except ValueError as e:
        raise SystemExit(f"bad bus settings: {e}") from e
    return open_or_exit(settings)


@record_app.callback()
def record(
    ctx: typer.Context,
    output: Path = typer.Option(None, "-o", "--output", help="MCAP file to write"),
    keys_: str = typer.Option("**", "--keys", help="key suffix pattern, e.g. 'camera/*'"),
    duration: float = typer.Option(0.0, help="seconds to record (0: until Ctrl-C / SIGTERM)"),
    compression: str = typer.Option("zstd", help="zstd | lz4 | none"),
    max_queue: int = typer.Option(4096, help="samples waiting for the writer before drops"),
    max_queue_mb: int = typer.Option(256, help="MB waiting for the writer before drops"),
    nice: int = typer.Option(10, help="CPU niceness of the recorder (0: as the services)"),
    connect: str | None = ConnectOpt,
    robot_id: str | None = RobotOpt,
) -> None:
    """Record to `-o FILE` until Ctrl-C or SIGTERM; the file is finished (valid) either way."""
    if ctx.invoked_subcommand is not None:
        return
    if output is None:
        raise typer.BadParameter("give -o/--output FILE.mcap (or a subcommand: info)")
    import os

    from recording.record import Recorder, run_until_signal

    if nice > 0:
        # Background work: on a small robot computer the recorder wakes on the very frames the
        # control loop is processing; a lower priority lets the loop go first (a recorder
        # that falls behind drops and counts, it never grows). Set before the session opens,
        # so Zenoh's threads and the writer thread inherit it (niceness is per thread).
        os.nice(nice)

    with bus_for(connect, robot_id) as bus:
        try:
            rec = Recorder(bus, output, keys_, max_queue, max_queue_mb << 20, compression)
        except (OSError, ValueError) as e:
            raise SystemExit(f"record: {e}") from e
        stats = run_until_signal(
            rec,
            duration or None,
            progress=lambda s: typer.echo(f"record: {s.summary()}", err=True),
            started=lambda: typer.echo(
                f"recording intentreact/{bus.robot_id}/{keys_} -> {output} (Ctrl-C to stop)"
            ),
        )
    typer.echo(f"record: {output}: {stats.summary()}")


@record_app.command("info")
def record_info(path: Path = typer.Argument(..., help="MCAP recording")) -> None:
    """Channels, message counts, rates and duration of a recording."""
    from recording.info import RecordingError, info, render

    try:
        typer.echo(render(info(path)))
    except RecordingError as e:
        raise SystemExit(str(e)) from e


def replay(
    path: Path = typer.Argument(..., help="MCAP recording"),
    rate: float = typer.Option(1.0, help="speed factor (2: twice as fast)"),
    keys_: list[str] = typer.Option([], "--keys", help="only these key patterns (repeatable)"),
    loop: bool = typer.Option(False, help="start over at the end"),
    restamp: bool = typer.Option(
        False, help="shift stamps to now (latency figures against this host's clock)"
    ),
    step_on: str = typer.Option(
        "", help="lock-step: wait for this key's message of the same seq, e.g. safety/cmd"
    ),
    step_timeout: float = typer.Option(10.0, help="seconds to wait for each --step-on reply"),
    connect: str | None = ConnectOpt,
    robot_id: str | None = RobotOpt,
) -> None:
    """Republish a recording onto the same keys (under this robot id) with its timing."""

    from recording.replay import replay as run

    stop = stop_on_signals()
    with bus_for(connect, robot_id) as bus:
        try:
            stats = run(bus, path, rate, keys_, loop, restamp, step_on or None, step_timeout, stop)
        except (OSError, ValueError) as e:
            raise SystemExit(f"replay: {e}") from e
    typer.echo(f"replay: {path}: {stats.summary()}")


def teleop(
    script: str = typer.Option(
        "", help='scripted keys instead of the terminal, e.g. "w w:3 a:1.5 x q" (key:hold s)'
    ),
    rate_hz: float = typer.Option(10.0, help="operator command publish rate"),
    connect: str | None = ConnectOpt,
    robot_id: str | None = RobotOpt,
) -> None:
    """Drive with the keyboard (w/s speed, a/d turn, x stop, q quit) through the safety
    service: it clamps, checks the BEV and stops when commands stop."""
    import signal
    import sys

    from recording.teleop import HELP, ScriptError, drive, parse_script, scripted_keys
    from shared import keys
    from shared.messages import VelocityCommand

    stopped: list[bool] = []
    signal.signal(signal.SIGTERM, lambda *_: stopped.append(True))
    restore = None
    if script:
        try:
            poll = scripted_keys(parse_script(script))
        except ScriptError as e:
            raise SystemExit(str(e)) from e
    elif sys.stdin.isatty():
        from recording.teleop import terminal_keys

        poll, restore = terminal_keys()
    else:
        raise SystemExit("teleop: stdin is not a terminal; pass --script KEYS")
    typer.echo(f"teleop: {HELP}")
    try:
        with bus_for(connect, robot_id) as bus:

            def publish(v: float, w: float) -> None:
                bus.publish(keys.TELEOP, VelocityCommand(v=v, w=w, reason="operator"))

            state = drive(publish, poll, rate_hz, typer.echo, lambda: bool(stopped))
    finally:
        if restore is not None:
            restore()
    typer.echo(f"teleop: done (v={state.v:.2f}, w={state.w:.2f})")


@teach_app.command("record")
def teach_record(
    output: Path = typer.Option(..., "-o", "--output", help="traversal .npz to write"),
    spacing: float = typer.Option(0.4, help="metres of path between kept frames"),
    duration: float = typer.Option(0.0, help="seconds (0: until Ctrl-C / SIGTERM)"),
    scene_seed: int = typer.Option(-1, help="scene id stored in the file (-1: a real place)"),
    connect: str | None = ConnectOpt,
    robot_id: str | None = RobotOpt,
) -> None:
    """Record a teach-run traversal from camera frames (and their poses) while the operator
    drives; Ctrl-C or SIGTERM writes it. Then: intentreact map build FILE -o map.irmap."""
    import time

    from recording.teach import TeachRun
    from shared import keys
    from shared.codec import CodecError
    from shared.messages import CameraFrame
    from shared.traversal import TraversalError, save_traversal

    stop = stop_on_signals()
    run = TeachRun(spacing=spacing)
    bad = 0
    with bus_for(connect, robot_id) as bus:
        chan = bus.channel(keys.FRAME, CameraFrame)
        typer.echo(f"teach: recording {bus.key(keys.FRAME)} every {spacing} m (Ctrl-C to stop)")
        deadline = time.monotonic() + duration if duration else float("inf")
        while not stop.is_set() and time.monotonic() < deadline:
            try:
                frame = chan.recv(0.1)
                kept = frame is not None and frame.robot_id == bus.robot_id and run.add(frame)
            except (CodecError, ValueError) as e:
                bad += 1  # bad input (or a frame without truth): counted, dropped, logged once
                if bad == 1:
                    typer.echo(f"teach: dropping a bad frame ({e})", err=True)
                continue
            if kept:
                typer.echo(f"teach: frame {len(run.frames)} at {run.travelled:.2f} m")
        chan.close()
    try:
        trav = run.traversal(scene_seed)
        path = save_traversal(output, trav)
    except (ValueError, TraversalError) as e:
        raise SystemExit(f"teach: {e}") from e
    typer.echo(
        f"teach: {path}: {len(trav.poses)} frames over {run.travelled:.2f} m "
        f"({run.seen} received, {bad} bad, {run.skipped_shape} of another size)"
    )
