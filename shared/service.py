"""The lifecycle every service uses: typed env config, an explicit receive loop over an
inbox fed by Zenoh callbacks, bad-input handling (log once per kind, count, drop), a
liveliness token at health/<name>, periodic stats, graceful SIGINT/SIGTERM shutdown.

`ServiceCore` holds everything except Zenoh, so it is testable with plain calls and the
in-process benchmark runs the very same code path."""

from __future__ import annotations

import difflib
import json
import logging
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Collection, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from shared import clock, codec, keys
from shared.bus import Bus, BusSettings
from shared.freshness import Freshness
from shared.messages import Message, ServiceStats

Out = list[tuple[str, Message]]


class ServiceConfig(BaseSettings):
    """Base of every service's config. Subclasses set `env_prefix="IR_<NAME>_"`; the bus
    part is common to all processes and read from `IR_*` (see BusSettings)."""

    model_config = SettingsConfigDict(env_prefix="IR_SERVICE_", extra="ignore")

    bus: BusSettings = Field(default_factory=BusSettings)
    stats_period_s: float = Field(1.0, gt=0)
    # a stream input that arrives this much later than its key's quickest recent delivery is
    # stale (shared.freshness: judged on this host's clock only); <= 0 disables
    max_age_s: float = 2.0
    # run as if this host's clock were off by this many seconds (tests of clock-safe freshness)
    clock_offset_s: float = Field(0.0, allow_inf_nan=False)
    log_level: str = "INFO"


class Reject(Exception):
    """Raised by logic to drop an input as rejected with `reason` (counted, logged once)."""

    def __init__(self, reason: str, detail: str = "") -> None:
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason
        self.detail = detail


Inputs = dict[str, tuple[type[Message], str]]  # key suffix -> (message class, "latest"|"fifo")
Outputs = dict[str, type[Message]]  # key suffix -> message class


class Logic:
    """What a service's pure logic provides to the runtime. Subclasses set `inputs` and
    `outputs` (the declared dataflow: `intentreact graph` checks that every input has a
    producer) and implement `handle`; the other hooks default to doing nothing."""

    inputs: Inputs = {}
    outputs: Outputs = {}
    tick_hz: float | None = None  # call `tick` this often (None: never)
    watch: tuple[str, ...] = ()  # services whose liveliness `on_health` hears about

    def handle(self, key: str, msg: Message, now: float) -> Out:
        raise NotImplementedError(f"{type(self).__name__} declares inputs but no handle()")

    def tick(self, now: float) -> Out:
        return []

    def on_health(self, service: str, alive: bool, now: float) -> Out:
        return []

    def stats_extra(self) -> dict:
        return {}


@dataclass
class Counters:
    received: int = 0
    published: int = 0
    rejected: dict[str, int] = field(default_factory=dict)
    latencies_ms: deque = field(default_factory=lambda: deque(maxlen=1024))


class ServiceCore:
    """Decode → check → logic, with counting and once-per-kind logging. No Zenoh here."""

    def __init__(self, name: str, cfg: ServiceConfig, logic: Logic) -> None:
        self.name = name
        self.cfg = cfg
        self.logic = logic
        self.counters = Counters()
        self.log = logging.getLogger(f"intentreact.{name}")
        self._logged: set[tuple[str, str]] = set()
        self.freshness = Freshness()
        self.started = clock.now()

    def reject(self, key: str, reason: str, detail: str) -> None:
        c = self.counters.rejected
        c[reason] = c.get(reason, 0) + 1
        if (key, reason) not in self._logged:
            self._logged.add((key, reason))
            self.log.warning(
                "service=%s key=%s rejected=%s detail=%s (logged once per kind)",
                self.name,
                key,
                reason,
                detail,
            )

    def _run(self, key: str, fn: Any, *args: Any) -> Out:
        t0 = time.perf_counter()
        try:
            out = fn(*args) or []
        except Reject as e:
            self.reject(key, e.reason, e.detail)
            return []
        except Exception as e:  # logic bug on odd input: the service must not crash on input
            self.reject(key, "error", f"{type(e).__name__}: {e}")
            if ("traceback", key) not in self._logged:
                self._logged.add(("traceback", key))
                self.log.exception("service=%s key=%s logic error", self.name, key)
            return []
        self.counters.latencies_ms.append((time.perf_counter() - t0) * 1e3)
        return out

    def decode(self, key: str, payload: bytes) -> Message | None:
        """The input's message, or None after rejecting it (unknown key, codec error)."""
        spec = self.logic.inputs.get(key)
        if spec is None:
            self.reject(key, "unknown_key", key)
            return None
        try:
            return codec.decode(payload, spec[0])
        except codec.CodecError as e:
            self.reject(key, e.kind, e.detail)
            return None

    def on_payload(self, key: str, payload: bytes, now: float) -> Out:
        self.counters.received += 1
        msg = self.decode(key, payload)
        if msg is None:
            return []
        return self.on_message(key, msg, now, self.logic.inputs[key][1])

    def on_message(self, key: str, msg: Message, now: float, policy: str = "latest") -> Out:
        if msg.robot_id != self.cfg.bus.robot_id:
            self.reject(key, "robot_id", f"{msg.robot_id!r} != {self.cfg.bus.robot_id!r}")
            return []
        if policy == "latest" and self.cfg.max_age_s > 0:
            age = self.freshness.age(key, msg.stamp, now)
            if age > self.cfg.max_age_s:
                self.reject(key, "stale", f"seq={msg.seq} arrived {age:.3f}s late")
                return []
        return self._run(key, self.logic.handle, key, msg, now)

    def on_tick(self, now: float) -> Out:
        return self._run("tick", self.logic.tick, now)

    def on_health(self, service: str, alive: bool, now: float) -> Out:
        return self._run("health", self.logic.on_health, service, alive, now)

    def stats(self, now: float) -> ServiceStats:
        lat = np.array(self.counters.latencies_ms) if self.counters.latencies_ms else np.zeros(1)
        extra = self.logic.stats_extra()
        return ServiceStats(
            robot_id=self.cfg.bus.robot_id,
            stamp=now,
            service=self.name,
            received=self.counters.received,
            published=self.counters.published,
            rejected=dict(self.counters.rejected),
            latency_ms_p50=float(np.percentile(lat, 50)),
            latency_ms_p99=float(np.percentile(lat, 99)),
            uptime_s=now - self.started,
            extra=extra,
        )


@dataclass
class Event:
    kind: str  # "input" | "tick" | "health" | "stats" | "stop"
    key: str = ""
    payload: bytes = b""
    alive: bool = False


class Inbox:
    """Thread-safe inbox. 'latest' keys keep only the newest payload (a ring of one, so a
    slow service never works through a backlog of old frames); 'fifo' keys queue (bounded).

    Built from two C-level locks, not a `threading.Condition` (whose wait and notify run in
    Python and allocate a lock per wait): `_lock` guards the contents, and `_bell`, held
    while nothing is pending, is released by the first arrival to wake the taker. `_lock` is
    reentrant and a ring tolerates a bell already released: the SIGINT/SIGTERM handler calls
    `wake` on the taker's own thread, possibly in the middle of `take`."""

    def __init__(self, fifo_limit: int = 256) -> None:
        self._lock = threading.RLock()
        self._bell = threading.Lock()
        self._bell.acquire()
        self._rung = False  # the bell is released and not yet answered (under _lock)
        self._latest: dict[str, bytes] = {}
        self._fifo: deque[Event] = deque()
        self._fifo_limit = fifo_limit
        self.dropped = 0

    def _ring(self) -> None:  # under _lock
        if not self._rung:
            self._rung = True
            try:
                self._bell.release()
            except RuntimeError:  # released already: a handler ran inside take (see above)
                pass

    def put(self, key: str, payload: bytes, policy: str) -> None:
        with self._lock:
            if policy == "latest":
                if key in self._latest:
                    self.dropped += 1  # superseded before it was processed
                self._latest[key] = payload
            else:
                if len(self._fifo) >= self._fifo_limit:
                    self._fifo.popleft()
                    self.dropped += 1
                self._fifo.append(Event("input", key, payload))
            self._ring()

    def put_event(self, event: Event) -> None:
        with self._lock:
            self._fifo.append(event)
            self._ring()

    def wake(self) -> None:
        with self._lock:
            self._ring()

    def take(self, timeout: float) -> list[Event]:
        """Everything pending, waiting up to `timeout` s for something (or a wake)."""
        if not self._rung and timeout > 0:
            self._bell.acquire(True, timeout)  # holding it again once it returns True
        with self._lock:
            if self._rung:
                self._rung = False
                self._bell.acquire(False)  # re-hold it if the wait above did not
            events = list(self._fifo)
            self._fifo.clear()
            if self._latest:
                events += [Event("input", k, p) for k, p in self._latest.items()]
                self._latest.clear()
            return events


def events(
    inbox: Inbox, stop: threading.Event, ticks: dict[str, float], stats_period_s: float
) -> Iterator[Event]:
    """The process's event stream: inputs, each service's ticks (`ticks`: service -> Hz),
    stats deadlines; ends when `stop` is set."""
    now = time.monotonic()
    next_tick = {name: now + 1.0 / hz for name, hz in ticks.items()}
    next_stats = now + stats_period_s
    while not stop.is_set():
        due = min([next_stats, *next_tick.values()])
        yield from inbox.take(min(max(0.0, due - time.monotonic()), 0.25))
        now = time.monotonic()
        for name, at in next_tick.items():
            if now >= at:
                next_tick[name] = max(at + 1.0 / ticks[name], now)
                yield Event("tick", name)
        if now >= next_stats:
            next_stats = now + stats_period_s
            yield Event("stats")
    yield Event("stop")


def setup_logging(level: str) -> None:
    logging.basicConfig(
        level=getattr(logging, level.upper(), logging.INFO),
        format="%(asctime)s %(levelname)s %(name)s %(message)s",
    )


def run_service(
    name: str, cfg: ServiceConfig, logic: Logic, stop: threading.Event | None = None
) -> None:
    """Run `logic` on the bus until SIGINT/SIGTERM (or `stop`), then close the session."""
    run_services({name: (cfg, logic)}, stop)


class _Local:
    """The co-located services of one process: which of them read each key, and the
    in-memory hand-over of what one publishes to the others that read it."""

    def __init__(self, cores: dict[str, ServiceCore]) -> None:
        self.cores = cores
        self.readers: dict[str, list[ServiceCore]] = {}
        for core in cores.values():
            for key in core.logic.inputs:
                self.readers.setdefault(key, []).append(core)

    def policy(self, key: str) -> str:
        """fifo if any reader queues the key (nothing it needs may be superseded)."""
        pols = {c.logic.inputs[key][1] for c in self.readers[key]}
        return "fifo" if "fifo" in pols else "latest"

    def on_payload(self, key: str, payload: bytes, now: float) -> list[tuple[ServiceCore, Out]]:
        """Decode once for every reader of `key`; a bad payload is rejected by each."""
        readers = self.readers.get(key, [])
        if not readers:
            return []
        msg = readers[0].decode(key, payload)
        if msg is None:
            for core in readers:
                core.counters.received += 1
                if core is not readers[0]:
                    core.decode(key, payload)  # each reader counts and logs the rejection
            return []
        return self.on_message(key, msg, now)

    def on_message(self, key: str, msg: Message, now: float) -> list[tuple[ServiceCore, Out]]:
        out = []
        for core in self.readers.get(key, []):
            core.counters.received += 1
            out.append((core, core.on_message(key, msg, now, core.logic.inputs[key][1])))
        return out


def run_services(
    services: dict[str, tuple[ServiceConfig, Logic]], stop: threading.Event | None = None
) -> None:
    """Run one or more services in this process on one Zenoh session until SIGINT/SIGTERM
    (or `stop`). Each keeps its own liveliness token, stats and counters. What one publishes
    goes out on Zenoh to the rest of the stack and, when another service here reads that
    key, is handed to it in memory (no encode, no decode): co-location trades process
    isolation for the hops. Zenoh does not echo this process's publications back to it."""
    if not services:
        raise ValueError("run_services needs at least one service")
    names = list(services)
    first = services[names[0]][0]
    for n, (cfg, _logic) in services.items():
        if cfg.bus != first.bus or cfg.clock_offset_s != first.clock_offset_s:
            raise ValueError(
                f"co-located services share one session and clock: {n}'s bus settings or "
                f"clock offset differ from {names[0]}'s"
            )
    setup_logging(first.log_level)
    label = "+".join(names)
    log = logging.getLogger(f"intentreact.{label}")
    for n, (cfg, _logic) in services.items():
        for warning in unknown_env_warnings(type(cfg), n):
            log.warning(warning)
    stop = stop or threading.Event()
    inbox = Inbox()

    def on_signal(signum: int, _frame: Any) -> None:
        log.info("service=%s signal=%s stopping", label, signal.Signals(signum).name)
        stop.set()
        inbox.wake()

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, on_signal)
        signal.signal(signal.SIGTERM, on_signal)

    clock.set_offset(first.clock_offset_s)
    cores = {n: ServiceCore(n, cfg, logic) for n, (cfg, logic) in services.items()}
    local = _Local(cores)
    bus = Bus(first.bus, remote_only=len(services) > 1)
    handles: list[Any] = []

    def deliver(produced: list[tuple[ServiceCore, Out]], now: float) -> None:
        """Publish everything produced, then hand it to local readers, breadth first."""
        queue = deque(produced)
        while queue:
            core, out = queue.popleft()
            for key, msg in out:
                bus.publish(key, msg)
                core.counters.published += 1
                queue.extend(local.on_message(key, msg, now))

    try:
        for key in local.readers:
            pol = local.policy(key)
            handles.append(bus.listen(key, lambda p, k=key, pol=pol: inbox.put(k, p, pol)))
        watched = sorted({w for c in cores.values() for w in c.logic.watch})
        for service in watched:
            handles.append(
                bus.watch(
                    keys.health(service),
                    lambda k, alive: inbox.put_event(
                        Event("health", k.split("/", 1)[1], alive=alive)
                    ),
                )
            )
        # The liveliness token says "up": declared once every input is subscribed, so a
        # producer that waits for it never publishes into a subscription not yet there (the
        # router handles one session's declarations in order).
        for n in names:
            handles.append(bus.token(keys.health(n)))
        log.info(
            "service=%s robot=%s up inputs=%s", label, first.bus.robot_id, sorted(local.readers)
        )
        ticks = {n: c.logic.tick_hz for n, c in cores.items() if c.logic.tick_hz}
        for ev in events(inbox, stop, ticks, first.stats_period_s):
            now = clock.now()
            if ev.kind == "input":
                deliver(local.on_payload(ev.key, ev.payload, now), now)
            elif ev.kind == "tick":
                core = cores[ev.key]
                deliver([(core, core.on_tick(now))], now)
            elif ev.kind == "health":
                readers = [c for c in cores.values() if ev.key in c.logic.watch]
                deliver([(c, c.on_health(ev.key, ev.alive, now)) for c in readers], now)
            elif ev.kind == "stats":
                for n, core in cores.items():
                    bus.publish(keys.stats(n), core.stats(now))
            else:
                break
    finally:
        for h in handles:
            h.undeclare()
        bus.close()
        for n, core in cores.items():
            log.info(
                "service=%s stopped received=%d published=%d rejected=%s",
                n,
                core.counters.received,
                core.counters.published,
                core.counters.rejected,
            )


def config_env(cfg: ServiceConfig) -> dict[str, str]:
    """Environment variables that make a fresh `type(cfg)()` read back `cfg`: every field, so
    nothing else in the environment (a compose file's defaults) can change it; fields that are
    None are left out (unset reads back as None). The bus part is the launcher's (IR_*).
    Floats are written with repr, so they read back bit for bit."""
    prefix = cfg.model_config.get("env_prefix", "")
    env: dict[str, str] = {}
    for name in type(cfg).model_fields:
        if name == "bus":
            continue
        value = getattr(cfg, name)
        if value is None:
            continue
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, (list, tuple, dict)):
            text = json.dumps(value)
        else:
            text = repr(value) if isinstance(value, float) else str(value)
        env[f"{prefix}{name}".upper()] = text
    return env


# fields that change how a service logs and reports, never what it computes
REPORTING_FIELDS = frozenset({"bus", "log_level", "stats_period_s"})


def _prefixed_env(cls: type[ServiceConfig]) -> Iterator[tuple[str, str, str]]:
    """(NAME, field it would set, value) of the environment's variables with `cls`'s prefix,
    matched as pydantic-settings matches them (case-insensitively)."""
    prefix = str(cls.model_config.get("env_prefix", "")).upper()
    for name, value in sorted(os.environ.items()):
        if prefix and name.upper().startswith(prefix):
            yield name, name[len(prefix) :].lower(), value


def env_overrides(cls: type[ServiceConfig], explicit: Collection[str] = ()) -> dict[str, str]:
    """The variables of this process's environment that set a field of `cls`: those a
    caller's arguments (`explicit`, which win over the environment) leave to it, and not the
    ones that only change logging and stats. NAME -> value as set."""
    return {
        name: value
        for name, field_name, value in _prefixed_env(cls)
        if field_name in cls.model_fields
        and field_name not in explicit
        and field_name not in REPORTING_FIELDS
    }


def unknown_env(cls: type[ServiceConfig]) -> list[str]:
    """Variables with `cls`'s prefix that name none of its fields: the config ignores them
    without a word (a typo, or a setting that was removed)."""
    return [
        name for name, field_name, _ in _prefixed_env(cls) if field_name not in cls.model_fields
    ]


def unknown_env_warnings(cls: type[ServiceConfig], service: str) -> list[str]:
    """One line per unknown variable (`unknown_env`), with the nearest setting's name."""
    prefix = str(cls.model_config.get("env_prefix", "")).upper()
    known = [f"{prefix}{f}".upper() for f in cls.model_fields if f != "bus"]
    out = []
    for name in unknown_env(cls):
        near = difflib.get_close_matches(name.upper(), known, n=1)
        hint = f" (did you mean {near[0]}?)" if near else ""
        out.append(f"service={service} {name} names no setting of {service}: ignored{hint}")
    return out
