"""Simulator throughput: RGB + depth + instances frames/s at 160x120 and 320x240, scene build s;
and depth + instances only (no colour pass), what lock-step benchmark episodes render.

Run: .venv/bin/python bench/sim_fps.py [--frames 200] [--version 2]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from services.sim.geodesic import Geodesic  # noqa: E402
from services.sim.scene import generate_scene  # noqa: E402
from services.sim.sim_config import SimConfig  # noqa: E402
from services.sim.world import Simulator  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--version", type=int, default=1, help="scene generator version")
    args = ap.parse_args()
    print(f"scene version {args.version}")
    t = time.perf_counter()
    for s in range(10):
        generate_scene(s, args.version)
    print(
        f"scene generation: {(time.perf_counter() - t) / 10 * 1e3:.1f} ms per scene (mean of seeds 0-9)"
    )
    scene = generate_scene(args.seed, args.version)
    t = time.perf_counter()
    sim = Simulator(scene)
    print(
        f"MuJoCo model build: {(time.perf_counter() - t) * 1e3:.1f} ms ({len(scene.objects)} objects)"
    )
    sim.close()
    t = time.perf_counter()
    Geodesic(scene)
    print(f"geodesic grid + graph: {(time.perf_counter() - t) * 1e3:.1f} ms")
    for (w, h), rgb in (((160, 120), True), ((320, 240), True), ((320, 240), False)):
        sim = Simulator(scene, SimConfig(width=w, height=h))
        sim.reset((*scene.rooms[0].bounds.center, 0.0))
        sim.render(rgb=rgb)  # GL context and lookup table warm-up
        t = time.perf_counter()
        for _ in range(args.frames):
            sim.step(0.3, 0.4)
            sim.render(rgb=rgb)
        dt = time.perf_counter() - t
        what = "rgb + depth + instances" if rgb else "depth + instances, no colour pass"
        print(
            f"{w}x{h}: {args.frames / dt:.1f} frames/s (step + {what}, {dt / args.frames * 1e3:.2f} ms/frame)"
        )
        sim.close()


if __name__ == "__main__":
    main()
