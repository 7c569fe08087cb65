"""End-to-end loop latency: camera stamp (image rendered) -> velocity command received by the
simulator, through router + perception + planner + controller + safety over Zenoh with the
simulator in real time at each camera rate (10 Hz, as the demo, and 30 Hz), in each placement
(one process per service; the four co-located in one process), next to the very same stages
called in-process on the same kind of frames, measured in one run. At each rate it also counts the frames the stack dropped: frames the simulator rendered
(one truth message each) that no velocity command answered.

    .venv/bin/python bench/loop_latency.py [--seconds 30] [--camera-hz 10,30]
        [--placements separate,colocated] [--method intentreact]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from evaluation import methods  # noqa: E402
from evaluation.session import StackSession  # noqa: E402
from evaluation.stack import StackOptions, build_stack, map_for, service_configs  # noqa: E402
from services.sim.config import SimServiceConfig  # noqa: E402
from services.sim.episodes import make_episodes  # noqa: E402
from services.sim.geodesic import Geodesic  # noqa: E402
from services.sim.logic import SimLogic  # noqa: E402
from services.sim.scene import generate_scene  # noqa: E402
from services.sim.world import Simulator  # noqa: E402
from shared import codec, keys  # noqa: E402
from shared.messages import ServiceStats, SimReset, SimTruth, VelocityCommand  # noqa: E402


def pct(a, q):
    return float(np.percentile(a, q))


def in_process(method, map_path, ep, sim, geo, n: int) -> np.ndarray:
    """Frame ready -> command out, the four stages called in one process (the robot drives,
    stepped by the sim service's own logic at the demo's 10 Hz)."""
    stack = build_stack(method, map_path, ep.goal_object)
    world = SimLogic(
        SimServiceConfig(
            mode="lockstep", step_dt=0.1, max_steps=n + 1, max_age_s=0.0, scene_version=1
        ),
        world=(sim, geo),
    )
    world.begin(ep)
    out, lat = world.observe(time.time()), []
    for _ in range(n):
        frame = next(m for k, m in out if k == keys.FRAME)
        t0 = time.perf_counter()
        res = stack.publish(keys.FRAME, frame)
        lat.append(time.perf_counter() - t0)
        cmd = next((m for k, m in res if isinstance(m, VelocityCommand)), None)
        if cmd is None:
            cmd = VelocityCommand(**frame.header(), v=0.0, w=0.0, stopped=True)
        out = world.handle(keys.CMD, cmd, time.time())
        if not out:
            break
    return np.array(lat[5:]) * 1e3


TOGETHER = ("perception", "planner", "controller", "safety")


def distributed(
    method, map_path, ep, seconds: float, offset: float, camera_hz: float, colocated: bool
) -> dict:
    cfgs = service_configs(method, map_path, ep.goal_object, StackOptions(), lockstep=False)
    cfgs["sim"] = SimServiceConfig(
        mode="realtime",
        camera_hz=camera_hz,
        max_steps=1000000,
        scene_seed=ep.scene_seed,
        scene_version=1,
    )
    stats: dict[str, ServiceStats] = {}
    lat: list[float] = []
    frames: list[int] = []
    answered: set[int] = set()

    def on_truth(_k, p):
        frames.append(codec.decode(p, SimTruth).step)

    def on_stats(_k, p):
        s = codec.decode(p, ServiceStats)
        stats[s.service] = s

    def on_cmd(_k, p):  # the same measure taken by this client, as a cross-check
        c = codec.decode(p, VelocityCommand)
        answered.add(c.seq)
        if not c.stopped:
            lat.append((time.time() - c.stamp) * 1e3)

    with StackSession(
        cfgs, REPO / "runs" / "loop_latency.log", colocate=TOGETHER if colocated else ()
    ) as session:
        session.subscribe(keys.STATS_ALL, on_stats)
        session.subscribe(keys.CMD, on_cmd)
        session.subscribe(keys.SIM_TRUTH, on_truth)
        session.reset(SimReset(scene_seed=ep.scene_seed, task="imitate", heading_offset_deg=offset))
        time.sleep(3)  # warm-up: first inferences, caches
        lat.clear()
        first = len(frames)
        time.sleep(seconds)
        window = frames[first:-3]  # the last few may still be on their way
        sim_stats = stats.get("sim")
    extra = sim_stats.extra if sim_stats else {}
    return {
        "sim_p50": extra.get("loop_latency_ms_p50"),
        "sim_p99": extra.get("loop_latency_ms_p99"),
        "client": np.array(lat),
        "stages": {k: (v.latency_ms_p50, v.latency_ms_p99) for k, v in stats.items()},
        "frames": len(window),
        "dropped": sum(1 for f in window if f not in answered),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=30.0, help="measured seconds per rate")
    ap.add_argument("--camera-hz", default="10,30", help="comma list of camera rates")
    ap.add_argument(
        "--placements",
        default="separate,colocated",
        help="separate: one process per service; colocated: perception, planner, controller "
        "and safety in one (intentreact up --colocate), the simulator in its own",
    )
    ap.add_argument("--method", default="intentreact")
    ap.add_argument("--seed", type=int, default=100001)
    ap.add_argument("--offset", type=float, default=0.0)
    a = ap.parse_args()
    rates = [float(r) for r in a.camera_hz.split(",") if r.strip()]
    method = methods.get(a.method)
    scene = generate_scene(a.seed)
    sim, geo = Simulator(scene), Geodesic(scene)
    ep = make_episodes(a.seed, "imitate", 1, geodesic=geo)[0]
    map_path = map_for(ep, sim, REPO / "runs" / "maps")
    placements = [p for p in a.placements.split(",") if p]
    for p in placements:
        if p not in ("separate", "colocated"):
            raise SystemExit(f"--placements: unknown placement {p!r} (separate, colocated)")
    runs = {
        (hz, p): distributed(method, map_path, ep, a.seconds, a.offset, hz, p == "colocated")
        for hz in rates
        for p in placements
    }
    ip = in_process(method, map_path, ep, sim, geo, int(a.seconds * 10))
    print(f"method={a.method} seed={a.seed}, {a.seconds:.0f} s per camera rate")
    print(f"{'path':<40} {'p50 ms':>8} {'p99 ms':>8} {'frames':>7} {'dropped':>8}")
    summary = {"inprocess_p50": pct(ip, 50), "inprocess_p99": pct(ip, 99)}
    for (hz, place), d in runs.items():
        c = d["client"]
        period = 1e3 / hz
        print(
            f"{f'{place} {hz:g} Hz (sim-measured)':<40} {d['sim_p50']:8.2f} {d['sim_p99']:8.2f} "
            f"{d['frames']:7d} {d['dropped']:8d}"
        )
        print(f"{f'{place} {hz:g} Hz (client-measured)':<40} {pct(c, 50):8.2f} {pct(c, 99):8.2f}")
        ok = d["sim_p99"] <= period and d["dropped"] == 0
        print(
            f"  {place} {hz:g} Hz: p99 {'within' if ok else 'NOT within'} one frame period ({period:.1f} ms) "
            f"with {d['dropped']} frames dropped"
        )
        for k, (p50, p99) in sorted(d["stages"].items()):
            print(f"  stage {k:<11} handle p50 {p50:6.2f} ms  p99 {p99:6.2f} ms")
        summary[f"{place}_{hz:g}hz"] = {
            "p50": d["sim_p50"],
            "p99": d["sim_p99"],
            "frames": d["frames"],
            "dropped": d["dropped"],
        }
    print(f"{'in-process, same stages':<40} {pct(ip, 50):8.2f} {pct(ip, 99):8.2f}")
    for (hz, place), d in runs.items():
        print(f"ratio {place} ({hz:g} Hz) / in-process p50: {d['sim_p50'] / pct(ip, 50):.2f}")
    from bench.sim_fps import machine_line

    print(machine_line())
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
