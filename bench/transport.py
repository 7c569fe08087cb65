"""Round-trip time through the runtime (encode + Zenoh + decode + validation, both ways,
through a real `run_service` echo process) next to raw Zenoh bytes, measured in one run on
one router; plus small-message throughput.

    .venv/bin/python bench/transport.py [--n 300]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from shared import codec, keys  # noqa: E402
from shared.bus import Bus, BusSettings  # noqa: E402
from shared.messages import CameraFrame, IntentSelect  # noqa: E402
from shared.service import ServiceConfig, run_service  # noqa: E402

SIZES = {"1KB": (8, 16), "100KB": (80, 160), "1MB": (256, 512)}  # 8 bytes per pixel


def frame(shape: tuple[int, int], robot_id: str) -> CameraFrame:
    return CameraFrame(robot_id=robot_id, depth=np.ones(shape, np.float32),
                       instances=np.zeros(shape, np.int32), intrinsics=(1.0, 1.0, 0.0, 0.0))


class EchoLogic:
    inputs = {"bench/ping": (CameraFrame, "fifo"), "bench/small": (IntentSelect, "fifo")}

    def handle(self, key, msg, now):
        return [("bench/pong", msg)] if key == "bench/ping" else []


def serve(kind: str, endpoint: str, robot_id: str) -> None:
    settings = BusSettings(connect=[endpoint], robot_id=robot_id)
    if kind == "runtime":
        run_service("bench_echo", ServiceConfig(bus=settings, max_age_s=0), EchoLogic())
        return
    with Bus(settings) as bus:  # raw: bytes back as they came
        pub = bus.session.declare_publisher(bus.key("raw/pong"))
        bus.session.declare_subscriber(bus.key("raw/ping"), lambda s: pub.put(s.payload))
        threading.Event().wait()


def rtt(send, wait, n: int) -> np.ndarray:
    out = []
    for _ in range(n + 20):
        t0 = time.perf_counter()
        send()
        wait()
        out.append(time.perf_counter() - t0)
    return np.array(out[20:]) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=300)
    ap.add_argument("--serve", choices=["raw", "runtime"])
    ap.add_argument("--endpoint", default="")
    ap.add_argument("--robot", default="bench")
    a = ap.parse_args()
    if a.serve:
        serve(a.serve, a.endpoint, a.robot)
        return

    sys.path.insert(0, str(REPO))
    from tests.procs import Cluster, wait_until

    c = Cluster("bench")
    c.start_router()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    echoes = [subprocess.Popen([sys.executable, __file__, "--serve", k, "--endpoint", c.endpoint,
                                "--robot", "bench"], env=env) for k in ("raw", "runtime")]
    try:
        with c.bus() as bus:
            wait_until(lambda: keys.health("bench_echo") in bus.alive(keys.HEALTH_ALL), 20,
                       "runtime echo")
            got = threading.Event()
            box: list = []

            def on_pong(sample):
                box.append(sample.payload.to_bytes())
                got.set()

            def on_msg(_key, payload):
                box.append(codec.decode(payload, CameraFrame))
                got.set()

            subs = [bus.session.declare_subscriber(bus.key("raw/pong"), on_pong),
                    bus.subscribe("bench/pong", on_msg)]
            raw_pub = bus.session.declare_publisher(bus.key("raw/ping"))

            def waiter():
                if not got.wait(5):
                    raise TimeoutError("echo did not answer")
                got.clear()
                box.clear()

            # warm both paths until they answer
            wait_until(lambda: (raw_pub.put(b"x"), got.wait(0.2))[1], 20, "raw echo")
            waiter()
            print(f"{'size':>6} {'raw p50':>8} {'raw p99':>8} {'rt p50':>8} {'rt p99':>8} {'ratio p50':>9}")
            results = {}
            for name, shape in SIZES.items():
                msg = frame(shape, "bench")
                payload = codec.encode(msg)
                raw = rtt(lambda p=payload: raw_pub.put(p), waiter, a.n)
                run = rtt(lambda m=msg: bus.publish("bench/ping", m), waiter, a.n)
                r = np.percentile(run, 50) / np.percentile(raw, 50)
                results[name] = r
                print(f"{name:>6} {np.percentile(raw, 50):8.3f} {np.percentile(raw, 99):8.3f} "
                      f"{np.percentile(run, 50):8.3f} {np.percentile(run, 99):8.3f} {r:9.2f}  (ms, {len(payload)} B)")

            # throughput of small messages, one way, decoded + validated by the receiver
            count = [0]
            done = threading.Event()
            n_small = 20000

            def on_small(_k, p):
                codec.decode(p, IntentSelect)
                count[0] += 1
                if count[0] >= n_small:
                    done.set()

            subs.append(bus.subscribe("bench/small_out", on_small))
            with Bus(BusSettings(connect=[c.endpoint], robot_id="bench")) as sender:
                small = IntentSelect(robot_id="bench", source="operator")
                sender.publish("bench/small_out", small)  # declare + warm
                time.sleep(0.3)
                count[0] = 0
                t0 = time.perf_counter()
                for _ in range(n_small):
                    sender.publish("bench/small_out", small)
                done.wait(30)
                dt = time.perf_counter() - t0
            print(f"small messages (IntentSelect, {len(codec.encode(small))} B): "
                  f"{count[0] / dt:,.0f} msg/s encoded+published+decoded+validated")
            print(json.dumps({"ratio_p50": results}))
            for s in subs:
                s.undeclare()
    finally:
        for p in echoes:
            p.terminate()
            p.wait(5)
        c.close()


if __name__ == "__main__":
    main()
