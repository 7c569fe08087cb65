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


def render_fps(
    version: int = 1,
    size: tuple[int, int] = (320, 240),
    frames: int = 100,
    rgb: bool = True,
    seed: int = 1,
) -> float:
    """Step + render frames/s at `size`: the figure other benchmarks print beside theirs, so
    a reader can tell a slow machine from a slow change."""
    scene = generate_scene(seed, version)
    sim = Simulator(scene, SimConfig(width=size[0], height=size[1]))
    try:
        sim.reset((*scene.rooms[0].bounds.center, 0.0))
        sim.render(rgb=rgb)  # GL context and lookup table warm-up
        t = time.perf_counter()
        for _ in range(frames):
            sim.step(0.3, 0.4)
            sim.render(rgb=rgb)
        return frames / (time.perf_counter() - t)
    finally:
        sim.close()


def machine_line(version: int = 1) -> str:
    return f"this machine: bench/sim_fps.py {render_fps(version):.1f} frames/s at 320x240 rgb + depth + ids (scene version {version})"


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
        fps = render_fps(args.version, (w, h), args.frames, rgb, args.seed)
        what = "rgb + depth + instances" if rgb else "depth + instances, no colour pass"
        print(f"{w}x{h}: {fps:.1f} frames/s (step + {what}, {1e3 / fps:.2f} ms/frame)")


if __name__ == "__main__":
    main()
