"""Estimated-perception stage costs on a 320x240 synthetic textured frame, one thread.

    .venv/bin/python bench/perception_estimated.py [--runs 30] [--contrast 0.04] [--map-images 40]

Stages: RootSIFT extraction, mutual ratio matching, USAC essential verification, VLAD encode +
search of a map (cosine top-5, then re-ranking of the top 5 by verified inliers, reported
apart), and yaw from the matched pair. The robot frame is the map frame seen after a 15 deg
left turn and 0.4 m of travel over a two-plane scene (3 m and 6 m), so there is parallax.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from services.perception.estimated.features import (  # noqa: E402
    extract_rootsift,
    match_features,
    matched_points,
    verify_essential,
)
from services.perception.estimated.synthetic import (  # noqa: E402
    default_intrinsics,
    make_texture,
    two_plane_view,
)
from services.perception.estimated.vlad import PlaceIndex, train_vocabulary, vlad_encode  # noqa: E402
from services.perception.estimated.yaw import estimate_yaw  # noqa: E402


def p50_ms(fn: Callable[[], object], runs: int) -> float:
    fn()  # warm-up: first calls allocate OpenCV buffers
    ts = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return float(np.percentile(np.array(ts) * 1e3, 50))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--contrast", type=float, default=0.04, help="SIFT contrastThreshold")
    ap.add_argument("--map-images", type=int, default=40)
    ap.add_argument("--words", type=int, default=64)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    k = default_intrinsics()
    rng = np.random.default_rng(0)

    frame = make_texture((240, 320), rng)
    robot = two_plane_view(frame, math.radians(15), (0.4, 0.1, 0.0), k)
    fa = extract_rootsift(frame, args.contrast)
    fb = extract_rootsift(robot, args.contrast)
    pairs = match_features(fa, fb)
    pa, pb = matched_points(fa, fb, pairs)

    # A map of distinct textured images, the robot's own map image among them.
    maps = [fa] + [
        extract_rootsift(make_texture((240, 320), rng), args.contrast)
        for _ in range(args.map_images - 1)
    ]
    vocab = train_vocabulary(np.vstack([f.descriptors for f in maps]), k=args.words, seed=0)
    index = PlaceIndex(vocab, k)
    for f in maps:
        index.add(f)

    yaw = estimate_yaw(pa, pb, k)
    place = index.query(fb)
    print(
        f"frame 320x240: {len(fa)} / {len(fb)} keypoints (contrast {args.contrast}), "
        f"{len(pairs)} mutual matches, yaw {math.degrees(yaw.yaw):.2f} deg (true 15.00, "
        f"{yaw.method}, {yaw.inliers} inliers), place {place.best} (true 0)"
    )
    stages = {
        "rootsift extract": lambda: extract_rootsift(robot, args.contrast),
        "match (ratio + mutual)": lambda: match_features(fa, fb),
        "usac essential verify": lambda: verify_essential(pa, pb, k),
        f"vlad encode + search ({args.map_images} images)": lambda: index.search(
            vlad_encode(vocab, fb.descriptors), 5
        ),
        "vlad query incl. top-5 re-rank": lambda: index.query(fb),
        "yaw (essential + pose)": lambda: estimate_yaw(pa, pb, k),
    }
    print(f"p50 over {args.runs} runs, cv2 threads 1:")
    for name, fn in stages.items():
        print(f"  {name:<40s} {p50_ms(fn, args.runs):7.2f} ms")


if __name__ == "__main__":
    main()
