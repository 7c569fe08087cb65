"""`intentreact up`: the embedded router plus every service of docker-compose.yml, each its
own OS process, logs prefixed and interleaved, all stopped cleanly on Ctrl-C. The list of
services, their commands and environment come from docker-compose.yml so the two cannot drift."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parent.parent
COMPOSE = REPO / "docker-compose.yml"
ROUTER_SERVICE = "router"


@dataclass
class ServiceSpec:
    name: str
    command: list[str]
    env: dict[str, str]
    profiles: list[str]


def compose_services(path: Path = COMPOSE, profiles: tuple[str, ...] = ()) -> list[ServiceSpec]:
    """Services of the compose file active under `profiles` (router excluded)."""
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise SystemExit(f"cannot read {path}: {e}") from e
    out = []
    for name, svc in (doc.get("services") or {}).items():
        if name == ROUTER_SERVICE:
            continue
        prof = list(svc.get("profiles") or [])
        if prof and not set(prof) & set(profiles):
            continue
        cmd = svc.get("command")
        if isinstance(cmd, str):
            cmd = cmd.split()
        if not cmd:
            raise SystemExit(f"{path}: service {name!r} has no command")
        env = svc.get("environment") or {}
        if isinstance(env, list):
            env = dict(item.split("=", 1) for item in env)
        out.append(
            ServiceSpec(name, [str(c) for c in cmd], {k: str(v) for k, v in env.items()}, prof)
        )
    return out


def free_port() -> int:
    """A free TCP port on loopback for an embedded router."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def module_of(spec: ServiceSpec) -> str:
    """The Python module a compose command runs (`python -m MODULE`)."""
    cmd = spec.command
    if len(cmd) >= 3 and cmd[0] in ("python", "python3") and cmd[1] == "-m":
        return cmd[2]
    raise ValueError(f"service {spec.name!r}: command {cmd} is not 'python -m MODULE'")


def _pump(name: str, stream, width: int, lock: threading.Lock, sink) -> None:
    for line in iter(stream.readline, ""):
        with lock:
            sink.write(f"{name:<{width}} | {line}")
            sink.flush()


class Launcher:
    def __init__(
        self,
        port: int = 7447,
        profiles: tuple[str, ...] = (),
        env: dict[str, str] | None = None,
        with_router: bool = True,
        log_path: Path | None = None,
    ) -> None:
        """`log_path`: write the interleaved logs there instead of to stdout."""
        self.endpoint = f"tcp/127.0.0.1:{port}"
        self.specs = compose_services(profiles=profiles)
        self.extra_env = env or {}
        self.with_router = with_router
        self.procs: list[tuple[str, subprocess.Popen]] = []
        self._lock = threading.Lock()
        self._sink = open(log_path, "a") if log_path else sys.stdout  # noqa: SIM115

    def _spawn(self, name: str, argv: list[str], env: dict[str, str], width: int) -> None:
        full_env = {**os.environ, **env, "PYTHONUNBUFFERED": "1"}
        p = subprocess.Popen(
            argv,
            env=full_env,
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        threading.Thread(
            target=_pump, args=(name, p.stdout, width, self._lock, self._sink), daemon=True
        ).start()
        self.procs.append((name, p))

    def start(self) -> None:
        width = max([len(s.name) for s in self.specs] + [6])
        common = {"IR_CONNECT": json.dumps([self.endpoint])}
        if self.with_router:
            self._spawn(
                "router",
                [sys.executable, "-m", "shared.router"],
                {"IR_LISTEN": json.dumps([self.endpoint])},
                width,
            )
        for s in self.specs:
            argv = (
                [sys.executable, *s.command[1:]] if s.command[0].startswith("python") else s.command
            )
            self._spawn(s.name, argv, {**s.env, **common, **self.extra_env}, width)

    def stop(self, grace_s: float = 3.0) -> None:
        for _name, p in reversed(self.procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        deadline = time.monotonic() + grace_s
        for _name, p in self.procs:
            try:
                p.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()

    def wait(self) -> int:
        """Block until Ctrl-C/SIGTERM or until a service exits; then stop all."""
        stop = threading.Event()
        signal.signal(signal.SIGINT, lambda *_: stop.set())
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
        rc = 0
        while not stop.wait(0.2):
            dead = [(n, p.returncode) for n, p in self.procs if p.poll() is not None]
            if dead:
                print(f"launcher: {dead[0][0]} exited with code {dead[0][1]}; stopping all")
                rc = 1
                break
        self.stop()
        return rc
