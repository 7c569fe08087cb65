"""Learned instance segmentation on validation frames: mean best IoU, recall@0.5 and
precision@0.5 against the simulator's masks (objects, wall segments and door parts; floor and
ceiling count as background; GT masks under 20 px ignored), per camera height, and the time
per frame of the torch-free pipeline (preprocess + OpenCV dnn + post-processing), one thread.

    .venv/bin/python bench/segmentation.py [--model weights/seg/segmenter.onnx] [--seeds 900-909]

The frames are those of the model's validation scenes, drawn as training drew them (the
record beside the model names its config).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from services.perception.estimated.segmentation import Segmenter  # noqa: E402
from services.perception.estimated.segmentation_metrics import (  # noqa: E402
    object_scores,
    pool_scores,
)
from shared.conventions import training_seeds  # noqa: E402
from training.segmentation import RECORD_FILE, SegConfig, scene_observations  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", type=Path, default=Path("weights/seg/segmenter.onnx"))
    ap.add_argument("--seeds", help="validation scenes (default: the record's val_seeds)")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    record_path = args.model.parent / RECORD_FILE
    if not record_path.is_file():
        raise SystemExit(f"no training record {record_path} beside the model")
    fields = json.loads(record_path.read_text())["config"]
    cfg = SegConfig(**{**fields, "widths": tuple(fields["widths"])})
    seeds = training_seeds(args.seeds or cfg.val_seeds)
    seg = Segmenter(args.model)

    scores: dict[float, list] = {}
    seconds: list[float] = []
    for seed in seeds:
        frames, structure = scene_observations(seed, cfg)
        for o in frames:
            t = time.perf_counter()
            pred = seg(o.rgb, o.depth, o.camera_height, o.intrinsics)
            seconds.append(time.perf_counter() - t)
            scores.setdefault(o.camera_height, []).append(
                object_scores(pred, o.instances, structure)
            )
    print(f"model {args.model}, scenes {seeds[0]}..{seeds[-1]} ({len(seeds)}), version 2")
    print("camera | frames | GT masks | predictions | mean best IoU | recall@0.5 | precision@0.5")
    for h in sorted(scores, reverse=True):
        s = asdict(pool_scores(scores[h]))
        print(
            f"{h:.1f} m  | {len(scores[h]):6d} | {s['num_gt']:8d} | {s['num_pred']:11d} | "
            f"{s['mean_best_iou']:13.3f} | {s['recall']:10.3f} | {s['precision']:13.3f}"
        )
    ms = np.array(seconds[1:] or seconds) * 1e3  # the first call allocates OpenCV buffers
    print(
        f"time per {frames[0].depth.shape[1]}x{frames[0].depth.shape[0]} frame, one thread: "
        f"p50 {np.percentile(ms, 50):.1f} ms, p90 {np.percentile(ms, 90):.1f} ms"
    )


if __name__ == "__main__":
    main()
