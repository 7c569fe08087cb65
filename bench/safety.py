"""Benchmark: BEV build + waypoint refinement (+ arc check) per frame at 320x240.

Run: .venv/bin/python bench/safety.py [--frames N]. Synthetic depth of a room with boxes
(no simulator needed); prints p50 / p99 in milliseconds for each stage and in total."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from services.safety.arc_check import limit_speed  # noqa: E402
from services.safety.memory import ObstacleMemory  # noqa: E402
from services.safety.refine import refine_waypoint  # noqa: E402
from services.safety.synthetic import Box, default_intrinsics, render_depth  # noqa: E402
from shared.bev import BevBuilder  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=500)
    args = ap.parse_args()
    intr = default_intrinsics(320, 240)
    scenes = [
        [Box(1.0, 1.3, -5, 5)],  # wall 1 m ahead: refinement pulls back
        [Box(0.55, 1.5, 0.05, 1.5), Box(2.5, 2.8, -3, 3)],  # corner: slides
        [Box(3.0, 3.2, -5, 5), Box(1.5, 1.8, -1.2, -0.6)],  # mostly free
    ]
    depths = [render_depth(s, 320, 240, intr) for s in scenes]
    builder, memory = BevBuilder(), ObstacleMemory(2.0)
    rng = np.random.default_rng(0)
    t_bev, t_ref, t_total = [], [], []
    for i in range(args.frames):
        depth = depths[i % len(depths)]
        pose, stamp = (0.01 * i, 0.0, 0.0), 0.05 * i
        wp = (float(rng.uniform(0.5, 2.0)), float(rng.uniform(-0.6, 0.6)))
        t0 = time.perf_counter()
        bev = builder.build(depth, intr, 0.4, memory.recall(pose, stamp))
        memory.add(bev.obstacle_xy, pose, stamp)
        t1 = time.perf_counter()
        ref = refine_waypoint(bev, wp)
        limit_speed(bev, 0.5, 0.3, 0.5)
        t2 = time.perf_counter()
        if i >= 20:  # warm-up: caches and allocator
            t_bev.append(t1 - t0)
            t_ref.append(t2 - t1)
            t_total.append(t2 - t0)
        del ref
    for name, ts in (("bev+memory", t_bev), ("refine+arc", t_ref), ("total", t_total)):
        ms = np.array(ts) * 1e3
        print(
            f"{name:11s} p50 {np.percentile(ms, 50):6.3f} ms  p99 {np.percentile(ms, 99):6.3f} ms"
        )
    print(f"frames={len(t_total)} resolution=320x240 pixel_stride={builder.p.pixel_stride}")


if __name__ == "__main__":
    main()
