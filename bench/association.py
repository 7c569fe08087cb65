"""Association of masks across teach images (estimated map building): the precision and
recall of the zero-weight edges against the simulator's instance ids (each estimated mask
takes the majority GT id of its pixels; structure ids are not scored), per minimum score, on
the first imitate teach run of each scene (version 2, textured), each image against the next 3.

    .venv/bin/python bench/association.py [--seeds 900-909] [--masks seg|gt] [--scores 1,2,3,5,8]
        [--association features,depth] [--shares 0.3,0.5,0.7] [--gaps 0.5,1,none]
        [--odometry-noise 0.01,0.5]

--masks gt scores the association alone on the simulator's own masks; --masks seg on the
shipped segmenter's (weights/seg/segmenter.onnx), as `map build --perception estimated` does.
`features` (RootSIFT, per minimum verified matches) and `depth` (reprojection through the
teach run's depth and poses, per minimum share) are scored on the same masks side by side.
`--odometry-noise M,DEG` perturbs the teach poses the depth association reads as odometry
would: a random walk of M metres and DEG degrees (standard deviations) per teach image.
Choose thresholds on validation scenes (< 100000); report on evaluation scenes.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from evaluation.estimated_map import (  # noqa: E402
    ASSOCIATIONS,
    estimated_association,
    object_ids,
    object_purity,
    segment_traversal,
)
from services.perception.estimated.association import AssociationScores  # noqa: E402
from services.perception.estimated.segmentation import Segmenter  # noqa: E402
from services.planner.builder import build_map  # noqa: E402
from services.sim.traversal import imitate_teach_runs  # noqa: E402
from shared.conventions import parse_seeds  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="900-909")
    ap.add_argument("--masks", choices=["seg", "gt"], default="seg")
    ap.add_argument("--model", type=Path, default=Path("weights/seg/segmenter.onnx"))
    ap.add_argument("--scores", default="1,2,3,5,8", help="minimum verified matches per pair")
    ap.add_argument("--no-mutual", action="store_true", help="each mask's best, not mutual best")
    ap.add_argument("--association", default="features,depth", help="features, depth or both")
    ap.add_argument("--shares", default="0.3,0.5,0.7", help="depth: minimum shares of a mask")
    ap.add_argument(
        "--gaps", default="0.5", help="depth: how far apart two masks' 3D points may be, m (none)"
    )
    ap.add_argument("--odometry-noise", default="0,0", help="depth: M,DEG random walk per image")
    a = ap.parse_args()
    cv2.setNumThreads(1)
    kinds = [k for k in a.association.split(",") if k]
    for k in kinds:
        if k not in ASSOCIATIONS:
            raise SystemExit(f"--association: unknown {k!r} (" + ", ".join(ASSOCIATIONS) + ")")
    noise_m, noise_deg = (float(x) for x in a.odometry_noise.split(","))
    rng = np.random.default_rng(0)
    gaps = [None if g == "none" else float(g) for g in a.gaps.split(",")]
    runs = (
        [("features", float(k), None) for k in a.scores.split(",")] if "features" in kinds else []
    )
    if "depth" in kinds:
        runs += [("depth", float(k), g) for k in a.shares.split(",") for g in gaps]
    seg = Segmenter(a.model) if a.masks == "seg" else None
    totals = {k: AssociationScores(0, 0, 0) for k in runs}
    agree = {k: 0.0 for k in runs}
    nodes = 0
    pairs = images = 0
    t0 = time.perf_counter()
    seeds = parse_seeds(a.seeds)
    for seed in seeds:
        scene, (trav,) = imitate_teach_runs(seed, 2)
        gt = trav.instances
        if seg is None:
            labels = np.where(np.isin(gt, list(scene.structure_ids)), 0, gt).astype(np.int32)
        else:
            labels = segment_traversal(trav, seg)
        poses = np.array(trav.poses, np.float64)
        if noise_m or noise_deg:
            poses[:, :2] += np.cumsum(rng.normal(0.0, noise_m, (len(poses), 2)), axis=0)
            poses[:, 2] += np.cumsum(np.radians(rng.normal(0.0, noise_deg, len(poses))))
        by_kind = {}
        if "features" in kinds:
            by_kind["features"] = estimated_association(trav, labels, mutual=not a.no_mutual)
        if "depth" in kinds:
            by_kind["depth"] = estimated_association(replace(trav, poses=poses), labels, "depth")
        images += len(labels)
        pairs += len(next(iter(by_kind.values())).image_pairs(len(labels)))
        for k in runs:
            assoc = by_kind[k[0]]
            if k[0] == "features":
                assoc.min_score = int(k[1])
            else:
                assoc.min_share, assoc.max_gap = k[1], k[2]
            s = assoc.scores(gt, scene.structure_ids)
            topo = build_map(replace(trav, instances=labels), assoc, structure_ids=(0,))
            topo.node_instance = object_ids(topo)
            agree[k] += object_purity(topo, gt) * topo.num_nodes
            nodes += topo.num_nodes if k == runs[0] else 0
            t = totals[k]
            totals[k] = AssociationScores(
                t.num_edges + s.num_edges, t.num_correct + s.num_correct, t.num_true + s.num_true
            )
    print(
        f"masks={a.masks}, mutual={not a.no_mutual}, scenes {seeds[0]}..{seeds[-1]} ({len(seeds)}), {images} teach images, "
        f"{pairs} image pairs, {time.perf_counter() - t0:.0f} s, odometry noise "
        f"{noise_m:g} m / {noise_deg:g} deg per image"
    )
    print("association | minimum | edges | correct | true pairs | precision | recall | purity")
    for (kind, k, gap), s in totals.items():
        what = f"{int(k)} matches" if kind == "features" else f"share {k:g}"
        what += "" if kind == "features" else (", no gap" if gap is None else f", gap {gap:g} m")
        print(
            f"{kind:11s} | {what:>20s} | {s.num_edges:5d} | {s.num_correct:7d} | "
            f"{s.num_true:10d} | {s.precision:9.3f} | {s.recall:6.3f} | {agree[kind, k, gap] / nodes:6.3f}"
        )
    print(
        "purity: the share of map nodes whose true object is the most common one of their "
        "estimated object (the components of the same-object edges)"
    )


if __name__ == "__main__":
    main()
