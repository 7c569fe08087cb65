"""Round-trip time through the runtime next to raw Zenoh bytes, side by side in one run on
one embedded router (client mode, loopback, same host so zenoh may use shared memory), plus
small-message throughput.

    .venv/bin/python bench/transport.py [--n 400]

Each round trip starts and ends in this client process; the echoes are separate processes.
The three paths are measured interleaved (one of each per iteration, rotating order), so
machine noise hits all of them alike:

* ``raw-fwd``: the client puts a pre-encoded payload (``bytes``); a bare zenoh echo
  re-publishes the received ``ZBytes`` untouched (no Python copy; a payload in shared
  memory goes back as the same chunk); the client copies the answer into ``bytes``. This
  is zenoh itself: the floor.
* ``raw-bytes``: the same, but the echo copies the payload into ``bytes`` and publishes
  those, as any Python program that reads its input must.
* ``raw-codec``: the bare echo decodes + validates the payload into its message and encodes
  it again in its zenoh callback, and the client decodes the answer: the codec's share, with
  none of the service runtime (inbox, receive loop, counters, checks) around it.
* ``runtime``: the client ``Bus.publish``-es a ``CameraFrame`` (sets ``sent``, encodes,
  puts); the echo is a real ``run_service`` process (zenoh callback -> inbox -> receive
  loop -> decode + validate -> logic -> encode -> put); the client's ``Bus.subscribe``
  callback decodes and validates the answer.

Both clients copy the answer into ``bytes`` with the same helper; only the runtime client
encodes and decodes (that is what is being measured). Sizes are the encoded frame sizes.
Target: runtime p50 <= 1.5x raw at 100 KB and 1 MB.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import zenoh

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from shared import codec, keys  # noqa: E402
from shared.bus import Bus, BusSettings, payload_bytes  # noqa: E402
from shared.messages import CameraFrame, IntentSelect  # noqa: E402
from shared.service import Logic, ServiceConfig, run_service  # noqa: E402

SIZES = {"1KB": (8, 16), "100KB": (80, 160), "1MB": (256, 512)}  # 8 bytes per pixel
PATHS = ("raw-fwd", "raw-bytes", "raw-codec", "runtime")
WARMUP = 30


def frame(shape: tuple[int, int], robot_id: str) -> CameraFrame:
    return CameraFrame(
        robot_id=robot_id,
        depth=np.ones(shape, np.float32),
        instances=np.zeros(shape, np.int32),
        intrinsics=(1.0, 1.0, 0.0, 0.0),
    )


class EchoLogic(Logic):
    inputs = {"bench/ping": (CameraFrame, "fifo")}
    outputs = {"bench/pong": CameraFrame}

    def handle(self, key, msg, now):
        return [("bench/pong", msg)]


# zenoh's own shared-memory pool per session as zenoh comes (BusSettings turns it off)
ZENOH_SHM_TRANSPORT_BYTES: int = json.loads(
    zenoh.Config().get_json("transport/shared_memory/transport_optimization/pool_size")
)


def zenoh_default(settings: BusSettings) -> BusSettings:
    """The raw paths run zenoh as it comes: its own shared memory for 3 KB and up on (the
    runtime turns that off and writes payloads from 64 KiB into a pool of its own)."""
    return settings.model_copy(update={"shm_transport_bytes": ZENOH_SHM_TRANSPORT_BYTES})


def serve(kind: str, endpoint: str, robot_id: str) -> None:
    settings = BusSettings(connect=[endpoint], robot_id=robot_id)
    if kind == "runtime":
        run_service("bench_echo", ServiceConfig(bus=settings, max_age_s=0), EchoLogic())
        return
    with Bus(zenoh_default(settings)) as bus:
        s = bus.session
        fwd = s.declare_publisher(bus.key("raw/fwd/pong"))
        byt = s.declare_publisher(bus.key("raw/bytes/pong"))
        cod = s.declare_publisher(
            bus.key("raw/codec/pong"), congestion_control=zenoh.CongestionControl.BLOCK
        )

        def codec_echo(sample: zenoh.Sample) -> None:
            msg = codec.decode(payload_bytes(sample.payload), CameraFrame)
            msg.sent = time.time()
            cod.put(codec.encode(msg))

        handles = [
            s.declare_subscriber(bus.key("raw/fwd/ping"), lambda x: fwd.put(x.payload)),
            s.declare_subscriber(
                bus.key("raw/bytes/ping"), lambda x: byt.put(payload_bytes(x.payload))
            ),
            s.declare_subscriber(bus.key("raw/codec/ping"), codec_echo),
            bus.token("health/bench_raw"),
        ]
        threading.Event().wait()
        del handles


class Client:
    """One answer slot per path; `rtt` sends and blocks until that path answers."""

    def __init__(self, bus: Bus) -> None:
        self.bus = bus
        self.got = threading.Event()
        s = bus.session
        self.subs = [
            s.declare_subscriber(bus.key("raw/fwd/pong"), self._on_raw),
            s.declare_subscriber(bus.key("raw/bytes/pong"), self._on_raw),
            s.declare_subscriber(bus.key("raw/codec/pong"), self._on_decoded),
            bus.subscribe("bench/pong", self._on_msg),
        ]
        self.raw_pubs = {
            "raw-fwd": s.declare_publisher(bus.key("raw/fwd/ping")),
            "raw-bytes": s.declare_publisher(bus.key("raw/bytes/ping")),
            "raw-codec": s.declare_publisher(
                bus.key("raw/codec/ping"), congestion_control=zenoh.CongestionControl.BLOCK
            ),
        }

    def _on_raw(self, sample) -> None:
        self.last = payload_bytes(sample.payload)
        self.got.set()

    def _on_decoded(self, sample) -> None:
        self.last = codec.decode(payload_bytes(sample.payload), CameraFrame)
        self.got.set()

    def _on_msg(self, _key: str, payload: bytes) -> None:
        self.last = codec.decode(payload, CameraFrame)
        self.got.set()

    def sender(self, path: str, msg: CameraFrame, payload: bytes) -> Callable[[], None]:
        if path == "runtime":
            return lambda: self.bus.publish("bench/ping", msg)
        pub = self.raw_pubs[path]
        return lambda: pub.put(payload)

    def rtt(self, send: Callable[[], None]) -> float:
        t0 = time.perf_counter()
        send()
        if not self.got.wait(5):
            raise TimeoutError("echo did not answer within 5 s")
        dt = time.perf_counter() - t0
        self.got.clear()
        return dt

    def warm(self, send: Callable[[], None], what: str) -> None:
        deadline = time.monotonic() + 20
        while True:
            send()
            if self.got.wait(0.2):
                self.got.clear()
                return
            if time.monotonic() > deadline:
                raise TimeoutError(f"{what} echo never answered")


def measure(client: Client, n: int) -> dict[str, dict[str, np.ndarray]]:
    out: dict[str, dict[str, np.ndarray]] = {}
    for name, shape in SIZES.items():
        msg = frame(shape, client.bus.robot_id)
        payload = codec.encode(msg)
        senders = {p: client.sender(p, msg, payload) for p in PATHS}
        for p, send in senders.items():
            client.warm(send, p)
        times: dict[str, list[float]] = {p: [] for p in PATHS}
        for i in range(n + WARMUP):
            for j in range(len(PATHS)):  # rotate who goes first
                p = PATHS[(i + j) % len(PATHS)]
                t = client.rtt(senders[p])
                if i >= WARMUP:
                    times[p].append(t)
        out[name] = {p: np.array(v) * 1e3 for p, v in times.items()}
        out[name]["bytes"] = len(payload)
    return out


class _Counter:
    """Counts arrivals (decoding them when asked) and when the last one came."""

    def __init__(self, expected: type[IntentSelect] | None) -> None:
        self.expected = expected
        self.n = 0
        self.last = 0.0

    def __call__(self, _key: str, payload: bytes) -> None:
        if self.expected is not None:
            codec.decode(payload, self.expected)
        self.n += 1
        self.last = time.perf_counter()


def _rate(rx: Bus, send: Callable[[], None], key: str, decode: bool, n: int) -> float:
    counter = _Counter(IntentSelect if decode else None)
    sub = rx.subscribe(key, counter)
    while counter.n == 0:  # until the route exists
        send()
        time.sleep(0.01)
    time.sleep(0.1)
    counter.n = 0
    t0 = time.perf_counter()
    for _ in range(n):
        send()
    seen = -1
    while counter.n < n and counter.n != seen:  # stop once arrivals stall for 0.5 s
        seen = counter.n
        time.sleep(0.5)
    sub.undeclare()
    if counter.n < n:
        print(f"warning: {key}: only {counter.n} of {n} messages arrived", file=sys.stderr)
    return counter.n / max(counter.last - t0, 1e-9)


def throughput(endpoint: str, robot_id: str, n: int) -> dict[str, float]:
    """One way, between two sessions of this process: raw put(bytes) -> payload bytes
    against Bus.publish -> decode + validate. Both publishers use BLOCK (as the runtime's
    do), so neither rate counts dropped messages."""
    small = IntentSelect(robot_id=robot_id, source="operator")
    payload = codec.encode(small)
    settings = zenoh_default(BusSettings(connect=[endpoint], robot_id=robot_id))
    with Bus(settings) as rx, Bus(settings) as tx:
        raw_pub = tx.session.declare_publisher(
            tx.key("bench/small/raw"), congestion_control=zenoh.CongestionControl.BLOCK
        )
        rates = {
            "raw": _rate(rx, lambda: raw_pub.put(payload), "bench/small/raw", False, n),
            "runtime": _rate(
                rx, lambda: tx.publish("bench/small/rt", small), "bench/small/rt", True, n
            ),
        }
        raw_pub.undeclare()
    return {**rates, "bytes": len(payload)}


def report(res: dict, rates: dict) -> dict:
    hdr = f"{'size':>6} {'bytes':>8} " + " ".join(f"{p + ' p50/p99':>18}" for p in PATHS)
    print(hdr + f" {'rt/fwd':>7} {'rt/bytes':>8} {'hop +ms':>8}")
    summary = {}
    for name, r in res.items():
        p50 = {p: float(np.percentile(r[p], 50)) for p in PATHS}
        p99 = {p: float(np.percentile(r[p], 99)) for p in PATHS}
        cells = " ".join(f"{p50[p]:8.3f}/{p99[p]:<9.3f}" for p in PATHS)
        rf, rb = p50["runtime"] / p50["raw-fwd"], p50["runtime"] / p50["raw-bytes"]
        hop = (p50["runtime"] - p50["raw-fwd"]) / 2  # a round trip is two hops
        print(f"{name:>6} {r['bytes']:>8} {cells} {rf:7.2f} {rb:8.2f} {hop:8.3f}")
        summary[name] = {
            "p50_ms": p50,
            "p99_ms": p99,
            "ratio_fwd": rf,
            "ratio_bytes": rb,
            "hop_overhead_ms": hop,
        }
    print(
        "(ms; rt/fwd = runtime p50 / raw-fwd p50; targets <= 1.3 at 100KB and 1MB, <= 1.5 at "
        "1KB; hop +ms = what the runtime adds to each of the two hops, (runtime - raw-fwd) / 2, "
        "target <= 0.4; raw-codec - raw-bytes is the codec's share, runtime - raw-codec the "
        "runtime's)"
    )
    print(
        f"small messages (IntentSelect, {rates['bytes']} B, one way): "
        f"raw {rates['raw']:,.0f} msg/s, runtime {rates['runtime']:,.0f} msg/s "
        f"(encode + publish + decode + validate)"
    )
    summary["msg_per_s"] = {"raw": rates["raw"], "runtime": rates["runtime"]}
    return summary


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=400, help="round trips per path and size")
    ap.add_argument("--small", type=int, default=20000, help="messages for the msg/s figure")
    ap.add_argument("--serve", choices=["raw", "runtime"])
    ap.add_argument("--endpoint", default="")
    ap.add_argument("--robot", default="bench")
    a = ap.parse_args()
    if a.serve:
        serve(a.serve, a.endpoint, a.robot)
        return

    from shared.procs import Cluster, wait_until

    c = Cluster(a.robot)
    c.start_router()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    argv = [sys.executable, __file__, "--endpoint", c.endpoint, "--robot", a.robot, "--serve"]
    echoes = [subprocess.Popen([*argv, k], env=env) for k in ("raw", "runtime")]
    try:
        with c.bus(shm_transport_bytes=ZENOH_SHM_TRANSPORT_BYTES) as bus:
            want = {keys.health("bench_echo"), "health/bench_raw"}
            wait_until(lambda: want <= set(bus.alive(keys.HEALTH_ALL)), 20, "both echoes")
            client = Client(bus)
            res = measure(client, a.n)
            for s in client.subs:
                s.undeclare()
        rates = throughput(c.endpoint, a.robot, a.small)
        print(json.dumps(report(res, rates)))
        from bench.sim_fps import machine_line

        print(machine_line())
    finally:
        for p in echoes:
            p.terminate()
            p.wait(5)
        c.close()


if __name__ == "__main__":
    main()
