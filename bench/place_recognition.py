"""Place recognition and yaw on teach runs: recall@1 of GT-PR (the nearest map image by 2-D position,
as the GT localiser) and VLAD-PR (the shipped vocabulary, cosine top 5 re-ranked by verified
inliers) for robot-height query frames along the route, forward and reversed (the Reverse
task's view), each query moved up to 0.5 m off the route and turned up to 30 deg (seeded), as
a robot that does not retrace the teach run exactly. A prediction is right when its map image lies within 2 m of the query and
shares at least one object with it (>= 20 px of the same non-structure instance in both).

    .venv/bin/python bench/place_recognition.py [--seeds 100000-100009] [--plot results/perception/yaw.png]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from services.perception.estimated.features import extract_rootsift  # noqa: E402
from services.perception.estimated.vlad import PlaceIndex, load_vocabulary  # noqa: E402
from services.perception.estimated.yaw import wrap_angle, yaw_between  # noqa: E402
from services.sim.traversal import (  # noqa: E402
    first_imitate,
    frame_poses,
    offset_poses,
    render_traversal,
)
from shared.conventions import MIN_MASK_PIXELS, parse_seeds  # noqa: E402

RADIUS_M = 2.0


def objects(instances: np.ndarray, structure: set[int]) -> set[int]:
    ids, counts = np.unique(instances, return_counts=True)
    return {int(i) for i, c in zip(ids, counts, strict=True) if c >= MIN_MASK_PIXELS} - structure


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="100000-100009")
    ap.add_argument("--vocabulary", type=Path, default=Path("weights/vlad/vocabulary.npz"))
    ap.add_argument("--plot", type=Path, default=None, help="PNG of the yaw errors")
    a = ap.parse_args()
    cv2.setNumThreads(1)
    vocab = load_vocabulary(a.vocabulary)
    hits = {(m, d): [] for m in ("GT-PR", "VLAD-PR") for d in ("forward", "reverse")}
    query_ms: list[float] = []
    yaw_err: dict[str, list[float]] = {"forward": [], "reverse": []}
    yaw_tried = {"forward": 0, "reverse": 0}
    seeds = parse_seeds(a.seeds)
    for seed in seeds:
        with first_imitate(seed, 2) as (scene, sim, ep):
            structure = set(scene.structure_ids)
            teach = render_traversal(sim, ep.teach_route)
            rng = np.random.default_rng([seed, 7])
            queries = {}
            for direction, route in (
                ("forward", ep.teach_route),
                ("reverse", ep.teach_route[::-1]),
            ):
                poses = offset_poses(frame_poses(route), rng)
                obs = [sim.render(pose=p, camera_height=0.4) for p in poses]
                queries[direction] = (
                    np.stack([o.rgb for o in obs]),
                    np.stack([o.instances for o in obs]),
                    poses,
                )
        intr = tuple(float(k) for k in teach.intrinsics)
        index = PlaceIndex(vocab, intr)
        map_features = [extract_rootsift(im) for im in teach.rgb]
        for f in map_features:
            index.add(f)
        map_xy = teach.poses[:, :2]
        map_objects = [objects(i, structure) for i in teach.instances]
        for direction, (rgb, inst, poses) in queries.items():
            for t in range(len(poses)):
                xy = poses[t, :2]
                seen = objects(inst[t], structure)

                gt = int(np.argmin(np.hypot(*(map_xy - xy).T)))
                t0 = time.perf_counter()
                qf = extract_rootsift(rgb[t])
                best = index.query(qf).best
                est = yaw_between(map_features[best], qf, intr)
                yaw_tried[direction] += 1
                if est.accepted:
                    true = wrap_angle(poses[t, 2] - teach.poses[best, 2])
                    yaw_err[direction].append(math.degrees(abs(wrap_angle(est.yaw - true))))
                query_ms.append((time.perf_counter() - t0) * 1e3)
                for name, m in (("GT-PR", gt), ("VLAD-PR", best)):
                    near = np.hypot(*(map_xy[m] - xy)) <= RADIUS_M
                    hits[(name, direction)].append(bool(near and seen & map_objects[m]))
    print(f"scenes {seeds[0]}..{seeds[-1]} ({len(seeds)}), version 2, vocabulary k={vocab.k}")
    print("localiser | forward recall@1 | reverse recall@1 | queries")
    for m in ("GT-PR", "VLAD-PR"):
        f, r = hits[(m, "forward")], hits[(m, "reverse")]
        print(f"{m:9} | {np.mean(f):16.3f} | {np.mean(r):16.3f} | {len(f)} + {len(r)}")
    print(
        "yaw (VLAD-PR image + essential matrix) | accepted | error p50 | p90 | <= 2 deg | <= 5 deg"
    )
    for d in ("forward", "reverse"):
        e = np.array(yaw_err[d])
        acc = len(e) / max(yaw_tried[d], 1)
        if len(e):
            print(
                f"{d:37} | {acc:8.3f} | {np.percentile(e, 50):9.2f} | {np.percentile(e, 90):4.1f} | "
                f"{np.mean(e <= 2):8.3f} | {np.mean(e <= 5):8.3f}"
            )
        else:
            print(f"{d:37} | {acc:8.3f} | (none accepted)")
    if a.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 3.5))
        bins = np.linspace(0, 20, 41)
        for d in ("forward", "reverse"):
            e = np.clip(yaw_err[d], 0, 20)
            acc = len(e) / max(yaw_tried[d], 1)
            ax.hist(e, bins, alpha=0.6, label=f"{d} (accepted {100 * acc:.0f} %)")
        ax.set_xlabel("|yaw error| (deg, clipped at 20)")
        ax.set_ylabel("queries")
        ax.set_title("Essential-matrix yaw on evaluation scenes")
        ax.legend()
        a.plot.parent.mkdir(parents=True, exist_ok=True)
        fig.tight_layout()
        fig.savefig(a.plot)
        print(f"wrote {a.plot}")
    ms = np.array(query_ms)
    print(
        f"VLAD-PR query (RootSIFT + encode + search + 5 verifications), one thread: "
        f"p50 {np.percentile(ms, 50):.1f} ms, p90 {np.percentile(ms, 90):.1f} ms"
    )


if __name__ == "__main__":
    main()
