"""What recording costs and whether it loses anything.

1. Loop latency (camera stamp -> velocity command, measured by this client) of the real-time
   stack (router + 4 services + simulator at 10 Hz, each its own process) with and without a
   recorder process attached (`python -m recording record`, every key), in alternating
   segments of one run so drift and machine load hit both arms alike.
2. Loss: a publisher at 10 Hz (a 320x240 camera frame, an intent; 1 Hz stats) for
   `--minutes`, recorded by a recorder process; the file replayed in real time
   (`--replay-rate`) into a second recorder. Counts per channel must be equal.

    .venv/bin/python bench/recording.py [--seconds 15] [--segments 3] [--minutes 10]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from evaluation import methods  # noqa: E402
from evaluation.session import StackSession  # noqa: E402
from evaluation.stack import StackOptions, imitate_map, service_configs  # noqa: E402
from recording.info import info  # noqa: E402
from services.sim.config import SimServiceConfig  # noqa: E402
from shared import codec, keys  # noqa: E402
from shared.bus import Bus, BusSettings  # noqa: E402
from shared.messages import CameraFrame, Intent, ServiceStats, SimReset, VelocityCommand  # noqa: E402
from shared.procs import free_port  # noqa: E402


def start_recorder(endpoint: str, path: Path, *extra: str) -> subprocess.Popen:
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "recording",
            "record",
            "-o",
            str(path),
            "--connect",
            endpoint,
            *extra,
        ],
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    line = p.stdout.readline()
    if "recording" not in line:
        raise RuntimeError(f"recorder did not start: {line}{p.stdout.read()}")
    return p


def stop_recorder(p: subprocess.Popen) -> str:
    p.send_signal(signal.SIGTERM)
    out, _ = p.communicate(timeout=60)
    if p.returncode != 0:
        raise RuntimeError(f"recorder exited {p.returncode}: {out}")
    return out.strip().splitlines()[-1]


def latency(seconds: float, segments: int, seed: int, tmp: Path, rec_args: list[str]) -> dict:
    method = methods.get("intentreact")
    ep, map_path = imitate_map(seed, REPO / "runs" / "maps")
    cfgs = service_configs(method, map_path, ep.goal_object, StackOptions(), lockstep=False)
    cfgs["sim"] = SimServiceConfig(
        mode="realtime",
        camera_hz=10.0,
        max_steps=100000,
        scene_seed=ep.scene_seed,
        scene_version=1,
    )
    lat: list[float] = []

    def on_cmd(_k, p):
        c = codec.decode(p, VelocityCommand)
        if not c.stopped:
            lat.append((time.time() - c.stamp) * 1e3)

    arms: dict[str, list[float]] = {"without": [], "with": []}
    seg = seconds / segments
    with StackSession(cfgs, REPO / "runs" / "bench_recording.log") as session:
        session.subscribe(keys.CMD, on_cmd)
        reset = SimReset(scene_seed=ep.scene_seed, task="imitate")
        session.reset(reset)
        time.sleep(3)  # warm-up: first inferences, caches
        for i in range(segments):
            for arm in ("without", "with"):
                rec = None
                if arm == "with":
                    rec = start_recorder(session.endpoint, tmp / f"seg{i}.mcap", *rec_args)
                # every segment drives the same start of the episode: both arms see the same
                # scenes, and the robot never reaches the goal (a done episode sends no frames)
                session.reset(reset)
                time.sleep(1.0)  # the first frames (and the recorder's subscription) settle
                lat.clear()
                time.sleep(seg)
                arms[arm] += lat
                if rec is not None:
                    print(f"  segment {i}: {stop_recorder(rec)}", flush=True)
                time.sleep(0.5)
    return {k: np.array(v) for k, v in arms.items()}


def _frame(seq: int) -> CameraFrame:
    rng = np.random.default_rng(seq)
    return CameraFrame(
        seq=seq,
        rgb=rng.integers(0, 255, (240, 320, 3), np.uint8),
        depth=np.full((240, 320), 2.0, np.float32),
        instances=np.full((240, 320), 10, np.int32),
        intrinsics=(92.4, 92.4, 159.5, 119.5),
    )


def loss(minutes: float, replay_rate: float, tmp: Path) -> dict:
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    router = subprocess.Popen(
        [sys.executable, "-m", "shared.router"],
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO), "IR_LISTEN": json.dumps([endpoint])},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        time.sleep(1.0)
        first, second = tmp / "live.mcap", tmp / "replayed.mcap"
        frames = [_frame(i) for i in range(16)]  # distinct content, reused (not re-generated)
        rec = start_recorder(endpoint, first)
        time.sleep(1.0)
        sent = {keys.FRAME: 0, keys.intent("operator"): 0, keys.stats("bench"): 0}
        bus = Bus(BusSettings(connect=[endpoint], connect_timeout_ms=10000))
        t0 = time.monotonic()
        n = int(minutes * 60 * 10)
        for i in range(n):
            due = t0 + i * 0.1
            time.sleep(max(0.0, due - time.monotonic()))
            f = frames[i % 16]
            f.seq = i
            bus.publish(keys.FRAME, f)
            bus.publish(keys.intent("operator"), Intent(seq=i, source="operator", angle=0.0))
            sent[keys.FRAME] += 1
            sent[keys.intent("operator")] += 1
            if i % 10 == 0:
                bus.publish(keys.stats("bench"), ServiceStats(seq=i, service="bench"))
                sent[keys.stats("bench")] += 1
        time.sleep(1.0)
        bus.close()
        live_line = stop_recorder(rec)
        rec2 = start_recorder(endpoint, second)
        time.sleep(1.0)
        t = time.monotonic()
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "recording",
                "replay",
                str(first),
                "--rate",
                str(replay_rate),
                "--connect",
                endpoint,
            ],
            cwd=REPO,
            env={**os.environ, "PYTHONPATH": str(REPO)},
            capture_output=True,
            text=True,
        )
        replay_s = time.monotonic() - t
        if r.returncode != 0:
            raise RuntimeError(r.stdout + r.stderr)
        time.sleep(1.0)
        replayed_line = stop_recorder(rec2)
    finally:
        router.send_signal(signal.SIGINT)
        router.wait(10)

    def counts(path: Path) -> dict[str, int]:
        return {c.topic.split("/", 2)[2]: c.count for c in info(path).channels}

    return {
        "sent": sent,
        "recorded": counts(first),
        "replayed": counts(second),
        "live": live_line,
        "replay": replayed_line,
        "replay_s": replay_s,
        "bytes": first.stat().st_size,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=15.0, help="per arm, in total")
    ap.add_argument("--segments", type=int, default=3, help="alternations per arm")
    ap.add_argument("--seed", type=int, default=100001)
    ap.add_argument("--minutes", type=float, default=10.0, help="loss test length (0: skip)")
    ap.add_argument("--replay-rate", type=float, default=1.0)
    ap.add_argument("--skip-latency", action="store_true")
    ap.add_argument("--compression", default="zstd", help="the recorder's: zstd | lz4 | none")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="ir-bench-rec-") as d:
        tmp = Path(d)
        if not a.skip_latency:
            arms = latency(a.seconds, a.segments, a.seed, tmp, ["--compression", a.compression])
            p = {k: float(np.percentile(v, 50)) for k, v in arms.items()}
            p99 = {k: float(np.percentile(v, 99)) for k, v in arms.items()}
            print(
                f"loop latency, real-time stack at 10 Hz, {a.seconds:.0f} s per arm in {a.segments} alternating segments"
            )
            for k in ("without", "with"):
                print(
                    f"  {k + ' recorder':<18} n={len(arms[k]):4d}  p50 {p[k]:6.2f} ms  p99 {p99[k]:6.2f} ms"
                )
            overhead = (p["with"] - p["without"]) / p["without"] * 100
            print(f"  recorder overhead on p50: {overhead:+.1f} % (target <= 5 %)")
            print(
                json.dumps(
                    {"p50_without": p["without"], "p50_with": p["with"], "overhead_pct": overhead}
                )
            )
        if a.minutes > 0:
            r = loss(a.minutes, a.replay_rate, tmp)
            print(
                f"loss: {a.minutes:g} min at 10 Hz, replay at rate {a.replay_rate:g} ({r['replay_s']:.1f} s)"
            )
            print(f"  {'channel':<22} {'sent':>7} {'recorded':>9} {'replayed':>9}")
            for k in r["sent"]:
                print(
                    f"  {k:<22} {r['sent'][k]:7d} {r['recorded'].get(k, 0):9d} {r['replayed'].get(k, 0):9d}"
                )
            print(f"  live recorder: {r['live']}")
            print(f"  replay recorder: {r['replay']}")
            print(f"  file {r['bytes'] / 1e6:.1f} MB")
            lost = sum(r["sent"][k] - r["recorded"].get(k, 0) for k in r["sent"]) + sum(
                r["recorded"][k] - r["replayed"].get(k, 0) for k in r["recorded"]
            )
            print(json.dumps({"lost": lost, "sent": r["sent"], "replayed": r["replayed"]}))


if __name__ == "__main__":
    main()
