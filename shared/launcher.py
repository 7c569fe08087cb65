"""`intentreact up`: the embedded router plus every service of docker-compose.yml, each its
own OS process, logs prefixed and interleaved, all stopped cleanly on Ctrl-C. The list of
services, their commands and environment come from docker-compose.yml so the two cannot drift.

Like compose's `restart: unless-stopped`, a service that exits is restarted with a backoff
(1 s, doubling to 30 s; back to 1 s once it has stayed up for a minute) while the others keep
running; `restarts` and `last_exit` per service are published as `stats/launcher`."""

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

from shared import security

REPO = Path(__file__).resolve().parent.parent
COMPOSE = REPO / "docker-compose.yml"
ROUTER_SERVICE = "router"
COLOCATED = "colocated"  # the child that runs the co-located services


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


BACKOFF_START_S = 1.0
BACKOFF_MAX_S = 30.0
STABLE_S = 60.0  # up this long after a restart: the next failure starts the backoff afresh


@dataclass
class Supervised:
    """One child process and its restart bookkeeping."""

    name: str
    argv: list[str]
    env: dict[str, str]
    proc: subprocess.Popen | None = None
    restarts: int = 0
    last_exit: int | None = None
    backoff_s: float = BACKOFF_START_S
    restart_at: float | None = None  # monotonic time of the pending restart
    started_at: float = 0.0


class Launcher:
    def __init__(
        self,
        port: int = 7447,
        profiles: tuple[str, ...] = (),
        env: dict[str, str] | None = None,
        with_router: bool = True,
        log_path: Path | None = None,
        compose: Path = COMPOSE,
        colocate: tuple[str, ...] = (),
    ) -> None:
        """`log_path`: write the interleaved logs there instead of to stdout. `colocate`:
        run these services of the compose file in one process (`services.colocate`, child
        `colocated`) with the union of their environments; the rest as usual."""
        self.endpoint = f"tcp/127.0.0.1:{port}"
        self.specs = compose_services(compose, profiles=profiles)
        unknown = sorted(set(colocate) - {s.name for s in self.specs})
        if unknown:
            raise SystemExit(
                f"--colocate {','.join(colocate)}: {unknown} not among the services of "
                f"{compose} ({', '.join(s.name for s in self.specs)})"
            )
        self.colocate = tuple(colocate)
        self.extra_env = env or {}
        # IR_SECRETS_DIR (from `intentreact credentials`): every child authenticates as its
        # own name and the embedded router refuses anyone who does not (shared.security)
        self.secrets_dir = self.extra_env.get("IR_SECRETS_DIR") or os.environ.get(
            "IR_SECRETS_DIR", ""
        )
        if self.secrets_dir and not (Path(self.secrets_dir) / security.USERS_FILE).is_file():
            raise SystemExit(
                f"IR_SECRETS_DIR={self.secrets_dir!r} has no {security.USERS_FILE}: run "
                f"`intentreact credentials {self.secrets_dir}` first"
            )
        self.with_router = with_router
        self.children: list[Supervised] = []
        self._width = max([len(s.name) for s in self.specs] + [8])
        self._lock = threading.Lock()
        self._sink = open(log_path, "a") if log_path else sys.stdout  # noqa: SIM115

    @property
    def procs(self) -> list[tuple[str, subprocess.Popen]]:
        return [(c.name, c.proc) for c in self.children if c.proc is not None]

    def _say(self, text: str) -> None:
        with self._lock:
            self._sink.write(f"{'launcher':<{self._width}} | {text}\n")
            self._sink.flush()

    def _run(self, child: Supervised) -> None:
        full_env = {**os.environ, **child.env, "PYTHONUNBUFFERED": "1"}
        p = subprocess.Popen(
            child.argv,
            env=full_env,
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        threading.Thread(
            target=_pump,
            args=(child.name, p.stdout, self._width, self._lock, self._sink),
            daemon=True,
        ).start()
        child.proc, child.started_at, child.restart_at = p, time.monotonic(), None

    def identity(self, name: str) -> dict[str, str]:
        """The environment that makes a child authenticate as `name` ({} without secrets)."""
        return security.login_env(self.secrets_dir, name)

    def start(self) -> None:
        common = {"IR_CONNECT": json.dumps([self.endpoint])}
        if self.with_router:
            router_env = {"IR_LISTEN": json.dumps([self.endpoint])}
            if self.secrets_dir:
                users = Path(self.secrets_dir) / security.USERS_FILE
                router_env["IR_ROUTER_USERS_FILE"] = str(users)
            router = Supervised("router", [sys.executable, "-m", "shared.router"], router_env)
            self.children.append(router)
            self._run(router)
        together: dict[str, str] = {}
        for s in self.specs:
            if s.name in self.colocate:
                together.update(s.env)
                continue
            argv = (
                [sys.executable, *s.command[1:]] if s.command[0].startswith("python") else s.command
            )
            env = {**s.env, **self.identity(s.name), **common, **self.extra_env}
            child = Supervised(s.name, argv, env)
            self.children.append(child)
            self._run(child)
        if self.colocate:
            # one session, one identity: safety's when it is among them (only it may publish
            # the base's command), else the first's
            who = "safety" if "safety" in self.colocate else self.colocate[0]
            argv = [sys.executable, "-m", "services.colocate", *self.colocate]
            env = {**together, **self.identity(who), **common, **self.extra_env}
            child = Supervised(COLOCATED, argv, env)
            self.children.append(child)
            self._run(child)

    def supervise(self, now: float | None = None) -> None:
        """Notice exits and run due restarts (one pass; `wait` calls it in its loop)."""
        now = time.monotonic() if now is None else now
        for c in self.children:
            if c.restart_at is not None:
                if now >= c.restart_at:
                    c.restarts += 1
                    self._say(f"restarting {c.name} (restart {c.restarts})")
                    self._run(c)
                continue
            if c.proc is None or c.proc.poll() is None:
                continue
            c.last_exit = c.proc.returncode
            if now - c.started_at >= STABLE_S:
                c.backoff_s = BACKOFF_START_S
            c.restart_at = now + c.backoff_s
            self._say(
                f"{c.name} exited with code {c.last_exit}; restart in {c.backoff_s:g} s "
                "(the others keep running)"
            )
            c.backoff_s = min(2 * c.backoff_s, BACKOFF_MAX_S)

    def status(self) -> dict:
        """Per child: pid, alive, restarts, last exit code (the stats/launcher extra)."""
        return {
            c.name: {
                "pid": c.proc.pid if c.proc else None,
                "alive": c.proc is not None and c.proc.poll() is None and c.restart_at is None,
                "restarts": c.restarts,
                "last_exit": c.last_exit,
            }
            for c in self.children
        }

    def stop(self, grace_s: float = 3.0) -> None:
        for c in reversed(self.children):
            c.restart_at = None
            if c.proc is not None and c.proc.poll() is None:
                os.killpg(c.proc.pid, signal.SIGINT)
        deadline = time.monotonic() + grace_s
        for _name, p in self.procs:
            try:
                p.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()

    def wait(self, stats_period_s: float = 1.0) -> int:
        """Supervise until Ctrl-C/SIGTERM, publishing `stats/launcher`; then stop all."""
        stop = threading.Event()
        signal.signal(signal.SIGINT, lambda *_: stop.set())
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
        publisher = _StatsPublisher(self.endpoint, security.login(self.secrets_dir, "launcher"))
        next_stats = time.monotonic()
        try:
            while not stop.wait(0.05):
                self.supervise()
                if time.monotonic() >= next_stats:
                    next_stats = time.monotonic() + stats_period_s
                    publisher.publish(self.status())
        finally:
            publisher.close()
            self.stop()
        return 0


class _StatsPublisher:
    """`stats/launcher` on the router the launcher runs; quiet until the router answers."""

    def __init__(self, endpoint: str, login: dict[str, str]) -> None:
        self.endpoint = endpoint
        self.login = login  # BusSettings fields of the launcher's identity
        self.bus = None
        self.started = time.time()

    def publish(self, children: dict) -> None:
        from shared import keys
        from shared.bus import Bus, BusSettings
        from shared.messages import ServiceStats

        if self.bus is None:
            try:
                self.bus = Bus(
                    BusSettings(connect=[self.endpoint], connect_timeout_ms=200, **self.login)
                )
            except Exception:  # zenoh raises ZError while no router answers: try next period
                return
        now = time.time()
        self.bus.publish(
            keys.stats("launcher"),
            ServiceStats(
                stamp=now, service="launcher", uptime_s=now - self.started, extra=children
            ),
        )

    def close(self) -> None:
        if self.bus is not None:
            self.bus.close()
