"""`intentreact record`: every sample under `intentreact/<robot_id>/<PATTERN>` into an MCAP
file, payload bytes exactly as they crossed the wire.

One channel per (key, schema, schema version); the channel metadata names the schema, its
version, the key suffix and the robot id. log_time is when the recorder received the
sample, publish_time the message's own `sent` (the publishing stage's clock) when its header
decodes, else the log time. Samples that do not decode are recorded too, on a channel of
schema "unknown".

Memory is bounded: the Zenoh callback only appends to a queue capped in samples and bytes;
one writer thread drains it to disk. When the writer falls behind, new samples are dropped
and counted per key (the counts land in the file's `intentreact.recording` metadata), never
queued without bound. On SIGINT/SIGTERM the subscription closes, the queue drains and the
writer finishes, so the file always ends with its summary and index."""

from __future__ import annotations

import logging
import signal
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh
from mcap.writer import CompressionType, Writer

from recording.payload import UNKNOWN, peek
from shared import keys
from shared.bus import Bus, payload_bytes

log = logging.getLogger("intentreact.record")

MESSAGE_ENCODING = "intentreact-msgpack"  # u32 header length | msgpack header | raw arrays
METADATA_NAME = "intentreact.recording"
COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}


@dataclass
class RecordStats:
    received: int = 0
    written: int = 0
    dropped: Counter = field(default_factory=Counter)  # key suffix -> samples dropped
    unknown: int = 0  # samples whose header did not decode (recorded as "unknown")
    max_queued: int = 0

    def summary(self) -> str:
        return (
            f"received={self.received} written={self.written} "
            f"dropped={sum(self.dropped.values())} unknown={self.unknown} "
            f"max_queued={self.max_queued}"
        )


class BoundedQueue:
    """Samples waiting for the writer, capped in count and bytes: `put` never blocks the
    Zenoh callback thread; it drops (and reports it) when either cap is reached.

    `take` hands out a batch once the traffic pauses for `quiet_s`: on a robot the messages
    come in bursts (a frame, then each stage's output within a few milliseconds), and the
    writer's copying and compressing in that burst would compete for the CPU with the very
    stages that burst is made of. A batch is never held longer than `max_hold_s`, nor past
    half of either cap, so a busy bus still drains."""

    def __init__(
        self, max_items: int, max_bytes: int, quiet_s: float = 0.02, max_hold_s: float = 0.5
    ) -> None:
        self._cond = threading.Condition()
        self._items: deque[tuple[str, Any, int]] = deque()  # key, payload, log time
        self._bytes = 0
        self._last_put = 0.0
        self._closing = False
        self.max_items = max_items
        self.max_bytes = max_bytes
        self.quiet_s = quiet_s
        self.max_hold_s = max_hold_s

    def put(self, item: tuple[str, Any, int]) -> bool:
        with self._cond:
            n = len(item[1])
            if len(self._items) >= self.max_items or self._bytes + n > self.max_bytes:
                return False
            self._items.append(item)
            self._bytes += n
            self._last_put = time.monotonic()
            if len(self._items) == 1:  # only an idle writer needs waking; it polls the rest
                self._cond.notify()
            return True

    def _hold(self) -> bool:
        if self._closing or not self._items:
            return False
        full = len(self._items) * 2 >= self.max_items or self._bytes * 2 >= self.max_bytes
        return not full and time.monotonic() - self._last_put < self.quiet_s

    def take(self, timeout: float) -> list[tuple[str, Any, int]]:
        with self._cond:
            if not self._items:
                self._cond.wait(timeout)
            deadline = time.monotonic() + self.max_hold_s
            while self._hold() and time.monotonic() < deadline:
                self._cond.wait(self.quiet_s)
            out = list(self._items)
            self._items.clear()
            self._bytes = 0
            return out

    def __len__(self) -> int:
        return len(self._items)

    def wake(self) -> None:
        """Stop holding batches (the recorder is stopping) and wake the writer."""
        with self._cond:
            self._closing = True
            self._cond.notify_all()


class McapSink:
    """The writer side: channels registered on first use, one message record per sample."""

    def __init__(self, path: Path, robot_id: str, compression: str = "zstd") -> None:
        self.path = path
        self.robot_id = robot_id
        self._file = open(path, "wb")  # noqa: SIM115 -- closed in finish()
        self.writer = Writer(self._file, compression=COMPRESSION[compression])
        self.writer.start(profile="", library="intentreact-record")
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str, int], int] = {}
        self._finished = False

    def _channel(self, suffix: str, schema: str, version: str) -> int:
        ck = (suffix, schema, version)
        cid = self._channels.get(ck)
        if cid is None:
            sid = self._schemas.get(schema)
            if sid is None:
                # Self-describing encoding (""): the codec's header names its fields; the
                # schema record only carries the name so viewers can group channels.
                sid = self.writer.register_schema(name=schema, encoding="", data=b"")
                self._schemas[schema] = sid
            cid = self.writer.register_channel(
                topic=keys.full(self.robot_id, suffix),
                message_encoding=MESSAGE_ENCODING,
                schema_id=sid,
                metadata={
                    "schema": schema,
                    "schema_version": str(version),
                    "suffix": suffix,
                    "robot_id": self.robot_id,
                },
            )
            self._channels[ck] = cid
        return cid

    def write(self, suffix: str, payload: bytes, log_ns: int, stats: RecordStats) -> None:
        h = peek(payload)
        if h.schema == UNKNOWN:
            stats.unknown += 1
        publish_ns = int(h.sent * 1e9) if h.sent > 0 else log_ns
        self.writer.add_message(
            channel_id=self._channel(suffix, h.schema, h.version),
            log_time=log_ns,
            data=payload,
            publish_time=publish_ns,
            sequence=h.seq & 0xFFFFFFFF,  # MCAP sequence is u32
        )
        stats.written += 1

    def finish(self, metadata: dict[str, str]) -> None:
        if self._finished:
            return
        self._finished = True
        self.writer.add_metadata(METADATA_NAME, metadata)
        self.writer.finish()
        self._file.close()


class Recorder:
    """Subscribe, queue, write. `start()` then `stop()` (or use as a context manager)."""

    def __init__(
        self,
        bus: Bus,
        path: str | Path,
        pattern: str = "**",
        max_queue: int = 4096,
        max_queue_bytes: int = 256 * 1024 * 1024,
        compression: str = "zstd",
    ) -> None:
        if compression not in COMPRESSION:
            raise ValueError(f"compression {compression!r}: choose one of {sorted(COMPRESSION)}")
        self.bus = bus
        self.path = Path(path)
        self.pattern = pattern
        self.stats = RecordStats()
        self.queue = BoundedQueue(max_queue, max_queue_bytes)
        self.sink = McapSink(self.path, bus.robot_id, compression)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._drain, name="mcap-writer", daemon=True)
        self._sub: Any = None
        self._logged_drop = False
        self.started = time.time()
        self.error: BaseException | None = None

    def _on_sample(self, sample: zenoh.Sample) -> None:
        # Zenoh's callback thread: no copy, no decoding, no I/O, never blocks. The payload
        # stays a zenoh buffer (a frame's shared-memory chunk, say) until the writer copies
        # it out in a quiet moment.
        self.stats.received += 1
        key = str(sample.key_expr)
        if not self.queue.put((key, sample.payload, time.time_ns())):
            self.stats.dropped[keys.suffix_of(self.bus.robot_id, key)] += 1
            if not self._logged_drop:
                self._logged_drop = True
                log.warning("record: writer behind, dropping samples (counted per key)")
        else:
            self.stats.max_queued = max(self.stats.max_queued, len(self.queue))

    def _drain(self) -> None:
        try:
            while True:
                batch = self.queue.take(0.1)
                for key, payload, log_ns in batch:
                    suffix = keys.suffix_of(self.bus.robot_id, key)
                    self.sink.write(suffix, payload_bytes(payload), log_ns, self.stats)
                if not batch and self._stop.is_set():
                    return
        except BaseException as e:  # a full disk: keep it for stop() to report
            self.error = e
            log.exception("record: writer failed")

    def start(self) -> Recorder:
        self._thread.start()
        self._sub = self.bus.session.declare_subscriber(self.bus.key(self.pattern), self._on_sample)
        return self

    def stop(self) -> RecordStats:
        """Unsubscribe, write what is queued, finish the file (summary + index)."""
        if self._sub is not None:
            self._sub.undeclare()
            self._sub = None
        self._stop.set()
        self.queue.wake()
        if self._thread.is_alive():
            self._thread.join()
        self.sink.finish(
            {
                "robot_id": self.bus.robot_id,
                "pattern": self.pattern,
                "received": str(self.stats.received),
                "written": str(self.stats.written),
                "dropped": str(sum(self.stats.dropped.values())),
                "dropped_by_key": ",".join(
                    f"{k}={v}" for k, v in sorted(self.stats.dropped.items())
                ),
                "unknown": str(self.stats.unknown),
                "started": repr(self.started),
                "stopped": repr(time.time()),
            }
        )
        if self.error is not None:
            raise RuntimeError(f"recording to {self.path} failed: {self.error}") from self.error
        return self.stats

    def __enter__(self) -> Recorder:
        return self.start()

    def __exit__(self, *_exc: object) -> None:
        self.stop()


def run_until_signal(
    recorder: Recorder,
    duration_s: float | None = None,
    progress: Callable[[RecordStats], None] | None = None,
    period_s: float = 5.0,
    started: Callable[[], None] | None = None,
) -> RecordStats:
    """Record until SIGINT/SIGTERM (or `duration_s`), then finish the file. `started` is
    called once the subscription is declared."""
    stop = threading.Event()

    def on_signal(_signum: int, _frame: Any) -> None:
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        recorder.start()
        if started is not None:
            started()
        deadline = time.monotonic() + duration_s if duration_s else float("inf")
        next_report = time.monotonic() + period_s
        while not stop.is_set() and time.monotonic() < deadline:
            stop.wait(min(0.2, max(0.0, deadline - time.monotonic())))
            if progress is not None and time.monotonic() >= next_report:
                next_report += period_s
                progress(recorder.stats)
    finally:
        stats = recorder.stop()
        for s, h in old.items():
            signal.signal(s, h)
    return stats
