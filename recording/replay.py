"""`intentreact replay`: an MCAP recording republished onto the same key suffixes under the
current robot id, with the original spacing of log times divided by `rate`.

The payload goes out as recorded, except for the header's `robot_id` when the current robot
differs (receivers reject another robot's messages) and, with `restamp`, `stamp` and `sent`
shifted so each message keeps the age it had when recorded (services with wall-clock
staleness then accept a real-time recording).
The array bytes are never touched.

`step_on`: lock-step replay. After each message, wait until a message on that key carries the
same `seq` (e.g. `safety/cmd` for camera frames): the stack then sees each frame only after
it answered the previous one, exactly as under the lock-step simulator, so a recorded
lock-step episode replays bit for bit."""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import zenoh
from mcap.reader import make_reader

from recording.payload import peek, rewrite
from shared.bus import Bus

log = logging.getLogger("intentreact.replay")


@dataclass(frozen=True)
class Recorded:
    suffix: str
    payload: bytes
    log_ns: int


@dataclass
class ReplayStats:
    published: Counter = field(default_factory=Counter)  # key suffix -> messages
    step_timeouts: int = 0
    loops: int = 0
    late_ms_max: float = 0.0  # how far behind the schedule a message went out, worst case

    def summary(self) -> str:
        return (
            f"published={sum(self.published.values())} "
            f"({', '.join(f'{k}={v}' for k, v in sorted(self.published.items()))}) "
            f"step_timeouts={self.step_timeouts} late_max={self.late_ms_max:.1f}ms"
        )


def suffix_of(channel) -> str:
    """The key suffix of a channel: its metadata, else the topic minus `intentreact/<id>/`."""
    s = channel.metadata.get("suffix")
    if s:
        return s
    parts = channel.topic.split("/", 2)
    return parts[2] if len(parts) == 3 else channel.topic


def matches(patterns: list[str], suffix: str) -> bool:
    """Zenoh key-expression semantics (`*` one chunk, `**` any), on the suffix."""
    if not patterns:
        return True
    return any(zenoh.KeyExpr(p).includes(zenoh.KeyExpr(suffix)) for p in patterns)


def read(path: str | Path, patterns: list[str] | None = None) -> Iterator[Recorded]:
    """The file's messages of the matching keys, in log-time order."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        for _schema, channel, msg in reader.iter_messages(log_time_order=True):
            suffix = suffix_of(channel)
            if matches(patterns or [], suffix):
                yield Recorded(suffix, msg.data, msg.log_time)


class _Replies:
    """Latest `seq` heard on the step key, with a condition to wait on."""

    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.seen: set[int] = set()

    def on_sample(self, _key: str, payload: bytes) -> None:
        seq = peek(payload).seq
        with self.cond:
            self.seen.add(seq)
            self.cond.notify_all()

    def wait(self, seq: int, timeout: float) -> bool:
        with self.cond:
            return self.cond.wait_for(lambda: seq in self.seen, timeout)


def replay(
    bus: Bus,
    path: str | Path,
    rate: float = 1.0,
    patterns: list[str] | None = None,
    loop: bool = False,
    restamp: bool = False,
    step_on: str | None = None,
    step_timeout_s: float = 10.0,
    stop: threading.Event | None = None,
) -> ReplayStats:
    """Publish the recording; returns what went out. `stop` ends it early."""
    if rate <= 0:
        raise ValueError(f"rate {rate}: must be > 0")
    stop = stop or threading.Event()
    stats = ReplayStats()
    publishers: dict[str, zenoh.Publisher] = {}
    replies = _Replies() if step_on else None
    handles = [bus.subscribe(step_on, replies.on_sample)] if step_on else []
    try:
        while not stop.is_set():
            t_start = time.monotonic()
            first_ns: int | None = None
            for rec in read(path, patterns):
                if stop.is_set():
                    break
                if first_ns is None:
                    first_ns = rec.log_ns
                due = t_start + (rec.log_ns - first_ns) * 1e-9 / rate
                wait = due - time.monotonic()
                if wait > 0 and stop.wait(wait):
                    break
                stats.late_ms_max = max(stats.late_ms_max, -wait * 1e3)
                # restamp: each message keeps the age it had when it was recorded
                shift = time.time() - rec.log_ns * 1e-9
                payload = _retarget(rec.payload, bus.robot_id, restamp, shift)
                pub = publishers.get(rec.suffix)
                if pub is None:
                    # BLOCK: a replayed frame is never silently dropped under load
                    pub = bus.session.declare_publisher(
                        bus.key(rec.suffix), congestion_control=zenoh.CongestionControl.BLOCK
                    )
                    publishers[rec.suffix] = pub
                pub.put(payload)
                sent_at = time.monotonic()
                stats.published[rec.suffix] += 1
                if replies is not None:
                    seq = peek(rec.payload).seq
                    if not replies.wait(seq, step_timeout_s):
                        stats.step_timeouts += 1
                        log.warning(
                            "replay: no %s for seq %d in %.1f s", step_on, seq, step_timeout_s
                        )
                    # later messages keep their spacing from here, not from the file's start
                    t_start += time.monotonic() - sent_at
            stats.loops += 1
            if not loop or first_ns is None:
                break
    finally:
        for h in handles:
            h.undeclare()
        for p in publishers.values():
            p.undeclare()
    return stats


def _retarget(payload: bytes, robot_id: str, restamp: bool, shift: float) -> bytes:
    h = peek(payload)
    fields: dict = {}
    if h.robot_id and h.robot_id != robot_id:
        fields["robot_id"] = robot_id
    if restamp and h.stamp:
        fields["stamp"] = h.stamp + shift
        if h.sent:
            fields["sent"] = h.sent + shift
    return rewrite(payload, **fields) if fields else payload
