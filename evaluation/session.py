"""`StackSession`: the services of docker-compose.yml as their own processes on an embedded
router, configured from the same typed configs the in-process stack uses. Start, wait until
every liveliness token is up, reset an episode, collect the simulator's truth, stop. The
distributed benchmark, the demo and the loop-latency benchmark all drive the stack this way."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path

from shared import codec, keys, security
from shared.bus import Bus, BusSettings
from shared.launcher import Launcher
from shared.messages import SimReset, SimTruth
from shared.procs import free_port
from shared.service import ServiceConfig, config_env

SERVICES = ("perception", "planner", "controller", "safety", "sim")


class StackSession:
    def __init__(
        self,
        configs: dict[str, ServiceConfig],
        log_path: Path,
        startup_timeout_s: float = 120.0,
        restart: bool = False,
        robot_id: str | None = None,
        router_port: int | None = None,
        secrets_dir: Path | None = None,
        compose: Path | None = None,
        colocate: tuple[str, ...] = (),
    ) -> None:
        """`configs`: service name -> typed config; each becomes that service's environment.
        `restart`: supervise like `intentreact up` (a service that exits comes back with
        backoff); off, a crash stays visible as a missing service. `robot_id`: this stack's
        key namespace (default IR_ROBOT_ID); `router_port`: join the router already on that
        loopback port (another robot's stack) instead of starting one. `secrets_dir`
        (`intentreact credentials`): every service authenticates and this session's own bus
        is the operator. `compose`: the services of that file instead of the repository's.
        `colocate`: run these services in one process (Launcher)."""
        self.own_router = router_port is None
        self.port = free_port() if router_port is None else router_port
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.log_path = log_path
        self.startup_timeout_s = startup_timeout_s
        self.robot_id = robot_id or BusSettings().robot_id
        env: dict[str, str] = {"IR_ROBOT_ID": self.robot_id}
        self.secrets_dir = secrets_dir
        self.compose = compose
        self.colocate = colocate
        if secrets_dir is not None:
            env["IR_SECRETS_DIR"] = str(secrets_dir)
        for cfg in configs.values():
            env.update(config_env(cfg))
        self.env = env
        self.launcher: Launcher | None = None
        self.bus: Bus | None = None
        self._handles: list = []
        self.truths: dict[int, SimTruth] = {}
        self._done = threading.Event()
        self.restart = restart
        self._closing = threading.Event()
        self._supervisor: threading.Thread | None = None

    def __enter__(self) -> StackSession:
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self.launcher = Launcher(
            port=self.port,
            profiles=("sim",),
            env=self.env,
            log_path=self.log_path,
            with_router=self.own_router,
            **({"compose": self.compose} if self.compose else {}),
            colocate=self.colocate,
        )
        self.launcher.start()
        if self.restart:
            self._supervisor = threading.Thread(target=self._supervise, daemon=True)
            self._supervisor.start()
        try:
            self.bus = Bus(self.bus_settings(security.OPERATOR))
            self._handles.append(self.bus.subscribe(keys.SIM_TRUTH, self._on_truth))
            self.wait_healthy()
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def bus_settings(self, user: str) -> BusSettings:
        """Settings for a session of this stack's (authenticated as `user` with secrets)."""
        return BusSettings(
            connect=[self.endpoint],
            robot_id=self.robot_id,
            connect_timeout_ms=20000,
            **security.login(self.secrets_dir, user),
        )

    def _supervise(self) -> None:
        while not self._closing.wait(0.05):
            launcher = self.launcher
            if launcher is not None:
                launcher.supervise()

    def pid(self, service: str) -> int:
        """The running process of `service` (for tests that kill it)."""
        return self.launcher.status()[service]["pid"]

    def __exit__(self, *_exc: object) -> None:
        self._closing.set()
        if self._supervisor is not None:
            self._supervisor.join()
            self._supervisor = None
        for h in self._handles:
            h.undeclare()
        self._handles.clear()
        if self.bus is not None:
            self.bus.close()
            self.bus = None
        if self.launcher is not None:
            self.launcher.stop()
            self.launcher = None

    def alive(self) -> set[str]:
        return {s.split("/", 1)[1] for s in self.bus.alive(keys.HEALTH_ALL)}

    def wait_healthy(self) -> None:
        deadline = time.monotonic() + self.startup_timeout_s
        while (alive := self.alive()) < set(SERVICES):
            if time.monotonic() > deadline:
                raise RuntimeError(
                    f"services not up after {self.startup_timeout_s:.0f} s (alive: "
                    f"{sorted(alive)}); see {self.log_path}"
                )
            time.sleep(0.1)

    def subscribe(self, key: str, callback: Callable[[str, bytes], None]) -> None:
        self._handles.append(self.bus.subscribe(key, callback))

    def _on_truth(self, _key: str, payload: bytes) -> None:
        t = codec.decode(payload, SimTruth)
        self.truths[t.step] = t
        if t.done:
            self._done.set()

    def reset(self, reset: SimReset) -> None:
        """Start an episode; the truth of its steps collects in `truths`."""
        self.truths.clear()
        self._done.clear()
        self.bus.publish(keys.SIM_RESET, reset)

    def last_truth(self) -> SimTruth | None:
        return self.truths[max(self.truths)] if self.truths else None

    def wait_done(self, timeout_s: float) -> bool:
        return self._done.wait(timeout_s)
