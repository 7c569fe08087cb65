"""Place recognition on teach runs: recall@1 of GT-PR (the nearest map image by 2-D position,
as the GT localiser) and VLAD-PR (the shipped vocabulary, cosine top 5 re-ranked by verified
inliers) for robot-height query frames along the route, forward and reversed (the Reverse
task's view), each query moved up to 0.5 m off the route and turned up to 30 deg (seeded), as
a robot that does not retrace the teach run exactly. A prediction is right when its map image lies within 2 m of the query and
shares at least one object with it (>= 20 px of the same non-structure instance in both).

    .venv/bin/python bench/place_recognition.py [--seeds 100000-100009] [--vocabulary weights/vlad/vocabulary.npz]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from services.perception.estimated.features import extract_rootsift  # noqa: E402
from services.perception.estimated.vlad import PlaceIndex, load_vocabulary  # noqa: E402
from services.sim.episodes import make_episodes  # noqa: E402
from services.sim.geodesic import Geodesic  # noqa: E402
from services.sim.scene import generate_scene  # noqa: E402
from services.sim.traversal import frame_poses, render_traversal  # noqa: E402
from services.sim.world import Simulator  # noqa: E402
from shared.conventions import MIN_MASK_PIXELS, parse_seeds  # noqa: E402

RADIUS_M = 2.0


def objects(instances: np.ndarray, structure: set[int]) -> set[int]:
    ids, counts = np.unique(instances, return_counts=True)
    return {int(i) for i, c in zip(ids, counts, strict=True) if c >= MIN_MASK_PIXELS} - structure


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="100000-100009")
    ap.add_argument("--vocabulary", type=Path, default=Path("weights/vlad/vocabulary.npz"))
    a = ap.parse_args()
    cv2.setNumThreads(1)
    vocab = load_vocabulary(a.vocabulary)
    hits = {(m, d): [] for m in ("GT-PR", "VLAD-PR") for d in ("forward", "reverse")}
    query_ms: list[float] = []
    seeds = parse_seeds(a.seeds)
    for seed in seeds:
        scene = generate_scene(seed, 2)
        structure = set(scene.structure_ids)
        sim = Simulator(scene)
        try:
            ep = make_episodes(seed, "imitate", 1, geodesic=Geodesic(scene))[0]
            teach = render_traversal(sim, ep.teach_route)
            rng = np.random.default_rng([seed, 7])
            queries = {}
            for direction, route in (
                ("forward", ep.teach_route),
                ("reverse", ep.teach_route[::-1]),
            ):
                poses = frame_poses(route)
                poses = poses + np.column_stack(
                    [
                        rng.uniform(-0.5, 0.5, (len(poses), 2)),
                        np.radians(rng.uniform(-30, 30, len(poses))),
                    ]
                )
                obs = [sim.render(pose=p, camera_height=0.4) for p in poses]
                queries[direction] = (
                    np.stack([o.rgb for o in obs]),
                    np.stack([o.instances for o in obs]),
                    poses,
                )
        finally:
            sim.close()
        intr = tuple(float(k) for k in teach.intrinsics)
        index = PlaceIndex(vocab, intr)
        for im in teach.rgb:
            index.add(extract_rootsift(im))
        map_xy = teach.poses[:, :2]
        map_objects = [objects(i, structure) for i in teach.instances]
        for direction, (rgb, inst, poses) in queries.items():
            for t in range(len(poses)):
                xy = poses[t, :2]
                seen = objects(inst[t], structure)

                gt = int(np.argmin(np.hypot(*(map_xy - xy).T)))
                t0 = time.perf_counter()
                best = index.query(extract_rootsift(rgb[t])).best
                query_ms.append((time.perf_counter() - t0) * 1e3)
                for name, m in (("GT-PR", gt), ("VLAD-PR", best)):
                    near = np.hypot(*(map_xy[m] - xy)) <= RADIUS_M
                    hits[(name, direction)].append(bool(near and seen & map_objects[m]))
    print(f"scenes {seeds[0]}..{seeds[-1]} ({len(seeds)}), version 2, vocabulary k={vocab.k}")
    print("localiser | forward recall@1 | reverse recall@1 | queries")
    for m in ("GT-PR", "VLAD-PR"):
        f, r = hits[(m, "forward")], hits[(m, "reverse")]
        print(f"{m:9} | {np.mean(f):16.3f} | {np.mean(r):16.3f} | {len(f)} + {len(r)}")
    ms = np.array(query_ms)
    print(
        f"VLAD-PR query (RootSIFT + encode + search + 5 verifications), one thread: "
        f"p50 {np.percentile(ms, 50):.1f} ms, p90 {np.percentile(ms, 90):.1f} ms"
    )


if __name__ == "__main__":
    main()
