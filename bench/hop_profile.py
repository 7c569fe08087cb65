"""Where one runtime round trip spends its time: a timeline of each message from the
client's `Bus.publish` through a real `run_service` echo process and back, next to raw
zenoh's round trip measured interleaved in the same run.

    .venv/bin/python bench/hop_profile.py [--n 300] [--sizes 1KB,100KB,1MB]

Both processes stamp events with `time.perf_counter_ns` (CLOCK_MONOTONIC on Linux, one
clock for every process of the host), so segments that cross processes (zenoh's transit
through the router) are measured too. The stamps come from wrappers put around the
runtime's functions in this script only (payload copy, inbox, decode, logic, encode,
publish); the runtime itself carries no timers. Each wrapper costs about 0.3 us, so a
profiled round trip reads ~5 us slower than an unprofiled one. Segments are medians over
the round trips, so they need not sum exactly to the median total.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from bench.transport import SIZES, ZENOH_SHM_TRANSPORT_BYTES, EchoLogic, frame  # noqa: E402
from shared import bus as shared_bus  # noqa: E402
from shared import codec, keys  # noqa: E402
from shared import service as shared_service  # noqa: E402
from shared.bus import Bus, BusSettings  # noqa: E402
from shared.messages import CameraFrame  # noqa: E402
from shared.service import ServiceConfig, run_service  # noqa: E402

WARMUP = 30
ns = time.perf_counter_ns


def instrument(log: list[tuple[str, int]]) -> None:
    """Wrap the runtime's per-message steps in this process so each appends (event, ns)."""
    copy, put, take = shared_bus.payload_bytes, shared_service.Inbox.put, shared_service.Inbox.take
    dec, enc, publish = codec.decode, codec.encode, Bus.publish

    def payload_bytes(z):
        log.append(("copy", ns()))
        out = copy(z)
        log.append(("copied", ns()))
        return out

    def inbox_put(self, key, payload, policy):
        log.append(("callback", ns()))
        put(self, key, payload, policy)

    def inbox_take(self, timeout):
        events = take(self, timeout)
        if any(e.kind == "input" for e in events):
            log.append(("woke", ns()))
        return events

    def decode(data, expected=None, *a, **k):
        log.append(("decode", ns()))
        out = dec(data, expected, *a, **k)
        log.append(("decoded", ns()))
        return out

    def encode(msg, *a, **k):
        if type(msg) is not CameraFrame:
            return enc(msg, *a, **k)
        log.append(("encode", ns()))
        out = enc(msg, *a, **k)
        log.append(("encoded", ns()))
        return out

    def bus_publish(self, suffix, msg):
        if type(msg) is CameraFrame:
            log.append(("publish", ns()))
        out = publish(self, suffix, msg)
        if type(msg) is CameraFrame:
            log.append(("published", ns()))
        return out

    shared_bus.payload_bytes = payload_bytes
    shared_service.Inbox.put = inbox_put
    shared_service.Inbox.take = inbox_take
    codec.decode = decode
    codec.encode = encode
    Bus.publish = bus_publish


class _StampedEcho(EchoLogic):
    def __init__(self, log: list) -> None:
        self.log = log

    def handle(self, key, msg, now):
        self.log.append(("logic", ns()))
        return super().handle(key, msg, now)


def serve(endpoint: str, robot_id: str, out: str) -> None:
    log: list[tuple[str, int]] = []
    instrument(log)
    settings = BusSettings(connect=[endpoint], robot_id=robot_id)
    run_service("bench_echo", ServiceConfig(bus=settings, max_age_s=0), _StampedEcho(log))
    Path(out).write_text(json.dumps(log))


def split(log: list[tuple[str, int]], first: str, last: str) -> list[dict[str, int]]:
    """One dict of event -> ns per message: from each `first` event to the next `last`."""
    msgs, cur = [], None
    for ev, t in log:
        if ev == first:
            cur = {}
        if cur is not None:
            cur.setdefault(ev, t)
            if ev == last:
                msgs.append(cur)
                cur = None
    return msgs


# (label, process, from event, to event); "c" client, "e" echo
SEGMENTS = [
    ("client: encode", "c", "encode", "encoded"),
    ("client: shm copy + put", "c", "encoded", "published"),
    ("zenoh: client -> router -> echo callback", "ce", "published", "copy"),
    ("echo: payload copy (ZBytes -> bytes)", "e", "copy", "copied"),
    ("echo: callback -> receive loop (inbox, thread wake)", "e", "copied", "woke"),
    ("echo: loop -> decode", "e", "woke", "decode"),
    ("echo: decode + validate", "e", "decode", "decoded"),
    ("echo: checks (robot id, freshness) -> logic", "e", "decoded", "logic"),
    ("echo: logic -> encode", "e", "logic", "encode"),
    ("echo: encode", "e", "encode", "encoded"),
    ("echo: shm copy + put", "e", "encoded", "published"),
    ("zenoh: echo -> router -> client callback", "ec", "published", "copy"),
    ("client: payload copy", "c", "copy", "copied"),
    ("client: decode + validate", "c", "decode", "decoded"),
    ("client: callback -> waiting thread", "c", "decoded", "woke"),
]


def timeline(client: list[dict], echo: list[dict]) -> dict[str, np.ndarray]:
    seg: dict[str, list[float]] = {s[0]: [] for s in SEGMENTS}
    seg["total"] = []
    for c, e in zip(client, echo, strict=True):
        for label, where, a, b in SEGMENTS:
            if where == "ce":
                t0, t1 = c[a], e[b]
            elif where == "ec":
                t0, t1 = e[a], c[b]
            else:
                src = c if where == "c" else e
                t0, t1 = src[a], src[b]
            seg[label].append((t1 - t0) / 1e3)
        seg["total"].append((c["woke"] - c["publish"]) / 1e3)
    return {k: np.array(v) for k, v in seg.items()}


def measure(bus: Bus, name: str, n: int, log: list) -> tuple[list[dict], np.ndarray]:
    """n + WARMUP runtime round trips, interleaved with raw zenoh forward round trips."""
    got = threading.Event()

    def on_pong(_key, payload):
        codec.decode(payload, CameraFrame)
        got.set()

    def on_raw(sample):
        shared_bus.payload_bytes(sample.payload)
        got.set()

    s = bus.session
    subs = [
        bus.subscribe("bench/pong", on_pong),
        s.declare_subscriber(bus.key("raw/fwd/pong"), on_raw),
    ]
    raw_pub = s.declare_publisher(bus.key("raw/fwd/ping"))
    msg = frame(SIZES[name], bus.robot_id)
    payload = codec.encode(msg)
    raw = []
    for path in ("runtime", "raw"):  # routes exist once one answer came back
        deadline = time.monotonic() + 20
        while not got.is_set():
            bus.publish("bench/ping", msg) if path == "runtime" else raw_pub.put(payload)
            got.wait(0.2)
            if time.monotonic() > deadline:
                raise TimeoutError(f"the {path} echo never answered")
        got.clear()
    time.sleep(0.2)  # late duplicates of the warm-up
    del log[:]
    for i in range(n + WARMUP):
        msg.seq = i
        bus.publish("bench/ping", msg)
        if not got.wait(5):
            raise TimeoutError("echo did not answer within 5 s")
        log.append(("woke", ns()))
        got.clear()
        t0 = ns()
        raw_pub.put(payload)
        got.wait(5)
        raw.append((ns() - t0) / 1e3)
        got.clear()
    for sub in subs:
        sub.undeclare()
    raw_pub.undeclare()
    client = split(log, "publish", "woke")
    return client, np.array(raw)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=300, help="round trips per size")
    ap.add_argument("--sizes", default=",".join(SIZES))
    ap.add_argument("--serve", action="store_true")
    ap.add_argument("--endpoint", default="")
    ap.add_argument("--robot", default="bench")
    ap.add_argument("--out", default="")
    a = ap.parse_args()
    if a.serve:
        serve(a.endpoint, a.robot, a.out)
        return

    from shared.procs import Cluster, wait_until

    sizes = [s for s in a.sizes.split(",") if s]
    for s in sizes:
        if s not in SIZES:
            raise SystemExit(f"--sizes: unknown size {s!r}; choose from {', '.join(SIZES)}")
    results = {}
    for name in sizes:
        c = Cluster(a.robot)
        c.start_router()
        out = tempfile.mktemp(suffix=".json")
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        base = [sys.executable, __file__, "--endpoint", c.endpoint, "--robot", a.robot]
        echo = subprocess.Popen([*base, "--serve", "--out", out], env=env)
        raw = subprocess.Popen(
            [sys.executable, str(REPO / "bench" / "transport.py"), *base[2:], "--serve", "raw"],
            env=env,
        )
        log: list[tuple[str, int]] = []
        instrument(log)
        try:
            with c.bus(shm_transport_bytes=ZENOH_SHM_TRANSPORT_BYTES) as bus:
                want = {keys.health("bench_echo"), "health/bench_raw"}
                wait_until(lambda b=bus, w=want: w <= set(b.alive(keys.HEALTH_ALL)), 20, "echoes")
                client, raw_rtt = measure(bus, name, a.n, log)
        finally:
            for p in (echo, raw):
                p.terminate()
                p.wait(10)
            c.close()
        echo_msgs = split(json.loads(Path(out).read_text()), "copy", "published")
        os.unlink(out)
        # the warm-up's messages are in the echo's log too: keep the last len(client)
        seg = timeline(client[WARMUP:], echo_msgs[-len(client) :][WARMUP:])
        results[name] = (seg, raw_rtt[WARMUP:])
    report(results)
    from bench.sim_fps import machine_line

    print(machine_line())


def report(results: dict) -> None:
    names = list(results)
    print(f"{'segment (us, p50)':<54}" + "".join(f"{n:>10}" for n in names))
    for label, *_ in SEGMENTS:
        print(f"{label:<54}" + "".join(f"{np.median(results[n][0][label]):10.1f}" for n in names))
    print(
        f"{'runtime round trip':<54}"
        + "".join(f"{np.median(results[n][0]['total']):10.1f}" for n in names)
    )
    print(
        f"{'raw zenoh round trip (interleaved)':<54}"
        + "".join(f"{np.median(results[n][1]):10.1f}" for n in names)
    )
    print(
        f"{'ratio':<54}"
        + "".join(
            f"{np.median(results[n][0]['total']) / np.median(results[n][1]):10.2f}" for n in names
        )
    )


if __name__ == "__main__":
    main()
