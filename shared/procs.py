"""Real-process test support: free ports, an embedded router, service processes in their
own process group with readiness polled, teardown by SIGINT then SIGKILL, logs on failure."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from shared import security

REPO = Path(__file__).resolve().parent.parent


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until(pred: Callable[[], object], timeout: float, what: str, step: float = 0.01):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = pred()
        if v:
            return v
        time.sleep(step)
    raise TimeoutError(f"timed out after {timeout}s waiting for {what}")


class Proc:
    """One child process with its log in a temp file."""

    def __init__(self, name: str, argv: list[str], env: dict[str, str]) -> None:
        self.name = name
        self.argv = argv
        self.env = env
        self.log_path = Path(tempfile.mkstemp(prefix=f"ir-{name}-", suffix=".log")[1])
        self.p: subprocess.Popen | None = None
        self.start()

    def start(self) -> None:
        log = open(self.log_path, "a")
        self.p = subprocess.Popen(
            self.argv,
            cwd=REPO,
            env={**os.environ, "PYTHONUNBUFFERED": "1", **self.env},
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        log.close()

    @property
    def pid(self) -> int:
        return self.p.pid

    def alive(self) -> bool:
        return self.p is not None and self.p.poll() is None

    def signal(self, sig: int) -> None:
        if self.alive():
            os.killpg(self.p.pid, sig)

    def kill9(self) -> None:
        self.signal(signal.SIGKILL)
        self.p.wait(5)

    def stop(self, grace: float = 3.0) -> int | None:
        if self.p is None:
            return None
        self.signal(signal.SIGINT)
        try:
            self.p.wait(grace)
        except subprocess.TimeoutExpired:
            self.signal(signal.SIGKILL)
            self.p.wait(5)
        return self.p.returncode

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")


class Cluster:
    """A router on a free loopback port plus services connected to it, for one test. With
    `secrets_dir` (shared.security) the router demands authentication and applies access
    control, and each process started here authenticates as its name."""

    def __init__(self, robot_id: str, secrets_dir: Path | None = None) -> None:
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.robot_id = robot_id
        self.secrets_dir = secrets_dir
        self.procs: list[Proc] = []
        self.router: Proc | None = None

    def identity(self, user: str) -> dict[str, str]:
        return security.login_env(self.secrets_dir, user)

    def env(self, extra: dict[str, str] | None = None, user: str = "") -> dict[str, str]:
        return {
            "IR_CONNECT": json.dumps([self.endpoint]),
            "IR_ROBOT_ID": self.robot_id,
            **self.identity(user),
            **(extra or {}),
        }

    def start_router(self, extra: dict[str, str] | None = None) -> Proc:
        if self.router is None:
            env = {"IR_LISTEN": json.dumps([self.endpoint])}
            if self.secrets_dir is not None:
                env["IR_ROUTER_USERS_FILE"] = str(Path(self.secrets_dir) / "users.txt")
            self.router = Proc(
                "router", [sys.executable, "-m", "shared.router"], {**env, **(extra or {})}
            )
            self.procs.append(self.router)
        else:
            self.router.start()

        def listening() -> bool:
            with socket.socket() as s:
                return s.connect_ex(("127.0.0.1", self.port)) == 0

        wait_until(listening, 15, f"router on {self.endpoint}")
        return self.router

    def start(self, name: str, module: str, env: dict[str, str] | None = None) -> Proc:
        p = Proc(name, [sys.executable, "-m", module], self.env(env, user=name))
        self.procs.append(p)
        return p

    def bus(self, user: str = "operator", **kw):
        """A session of this test's own; with secrets it authenticates as `user`."""
        from shared.bus import Bus, BusSettings

        if user:
            kw = {**security.login(self.secrets_dir, user), **kw}
        return Bus(
            BusSettings(
                connect=[self.endpoint], robot_id=self.robot_id, connect_timeout_ms=10000, **kw
            )
        )

    def close(self) -> None:
        for p in reversed(self.procs):
            p.stop()

    def logs(self) -> str:
        return "\n".join(f"----- {p.name} -----\n{p.log()}" for p in self.procs)
