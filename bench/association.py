"""Association of masks across teach images (estimated map building): the precision and
recall of the zero-weight edges against the simulator's instance ids (each estimated mask
takes the majority GT id of its pixels; structure ids are not scored), per minimum score, on
the first imitate teach run of each scene (version 2, textured), each image against the next 3.

    .venv/bin/python bench/association.py [--seeds 900-909] [--masks seg|gt] [--scores 1,2,3,5,8]

--masks gt scores the association alone on the simulator's own masks; --masks seg on the
shipped segmenter's (weights/seg/segmenter.onnx), as `map build --perception estimated` does.
Choose thresholds on validation scenes (< 100000); report on evaluation scenes.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from evaluation.estimated_map import (  # noqa: E402
    estimated_association,
    segment_traversal,
)
from services.perception.estimated.association import AssociationScores  # noqa: E402
from services.perception.estimated.segmentation import Segmenter  # noqa: E402
from services.sim.traversal import imitate_teach_runs  # noqa: E402
from shared.conventions import parse_seeds  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="900-909")
    ap.add_argument("--masks", choices=["seg", "gt"], default="seg")
    ap.add_argument("--model", type=Path, default=Path("weights/seg/segmenter.onnx"))
    ap.add_argument("--scores", default="1,2,3,5,8", help="minimum verified matches per pair")
    ap.add_argument("--no-mutual", action="store_true", help="each mask's best, not mutual best")
    a = ap.parse_args()
    cv2.setNumThreads(1)
    thresholds = [int(s) for s in a.scores.split(",")]
    seg = Segmenter(a.model) if a.masks == "seg" else None
    totals = {k: AssociationScores(0, 0, 0) for k in thresholds}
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
        assoc = estimated_association(trav, labels, mutual=not a.no_mutual)
        images += len(labels)
        pairs += len(assoc.image_pairs(len(labels)))
        for k in thresholds:
            assoc.min_score = k
            s = assoc.scores(gt, scene.structure_ids)
            t = totals[k]
            totals[k] = AssociationScores(
                t.num_edges + s.num_edges, t.num_correct + s.num_correct, t.num_true + s.num_true
            )
    print(
        f"masks={a.masks}, mutual={not a.no_mutual}, scenes {seeds[0]}..{seeds[-1]} ({len(seeds)}), {images} teach images, "
        f"{pairs} image pairs, {time.perf_counter() - t0:.0f} s"
    )
    print("min score | edges | correct | true pairs | precision | recall")
    for k, s in totals.items():
        print(
            f"{k:9d} | {s.num_edges:5d} | {s.num_correct:7d} | {s.num_true:10d} | "
            f"{s.precision:9.3f} | {s.recall:6.3f}"
        )


if __name__ == "__main__":
    main()
