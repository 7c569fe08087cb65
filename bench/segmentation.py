"""Learned instance segmentation on validation frames: mean best IoU, recall@0.5 and
precision@0.5 against the simulator's masks (objects, wall segments and door parts; floor and
ceiling count as background; GT masks under 20 px ignored), per camera height, and the time
per frame of the torch-free pipeline (preprocess + OpenCV dnn + post-processing), one thread.

    .venv/bin/python bench/segmentation.py [--model weights/seg/segmenter.onnx] [--seeds 900-909]
        [--boundary 0.3,0.5 --fg 0.5 --min-seed 2]   # a grid of post-processing settings

Tune post-processing on validation scenes only (the default seeds); report on evaluation ones.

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

from services.perception.estimated.segmentation import PostProcess, Segmenter  # noqa: E402
from services.perception.estimated.segmentation_metrics import (  # noqa: E402
    object_scores,
    pool_scores,
)
from shared.conventions import parse_seeds  # noqa: E402
from training.segmentation import RECORD_FILE, SegConfig, scene_observations  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", type=Path, default=Path("weights/seg/segmenter.onnx"))
    ap.add_argument("--seeds", help="validation scenes (default: the record's val_seeds)")
    ap.add_argument("--fg", default="", help="comma list of foreground thresholds")
    ap.add_argument("--boundary", default="", help="comma list of boundary thresholds")
    ap.add_argument("--min-seed", default="", help="comma list of minimum seed sizes (px)")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    record_path = args.model.parent / RECORD_FILE
    if not record_path.is_file():
        raise SystemExit(f"no training record {record_path} beside the model")
    fields = json.loads(record_path.read_text())["config"]
    cfg = SegConfig(**{**fields, "widths": tuple(fields["widths"])})
    seeds = parse_seeds(args.seeds or cfg.val_seeds)
    base = PostProcess()

    def grid(text: str, default, kind):
        return [kind(v) for v in text.split(",") if v] or [default]

    settings = [
        PostProcess(fg_threshold=f, boundary_threshold=b, min_seed_pixels=m)
        for f in grid(args.fg, base.fg_threshold, float)
        for b in grid(args.boundary, base.boundary_threshold, float)
        for m in grid(args.min_seed, base.min_seed_pixels, int)
    ]
    segs = [Segmenter(args.model, p) for p in settings]
    scores: list[dict[float, list]] = [{} for _ in settings]
    seconds: list[float] = []
    for seed in seeds:
        frames, structure = scene_observations(seed, cfg)
        for o in frames:
            for k, seg in enumerate(segs):
                t = time.perf_counter()
                pred = seg(o.rgb, o.depth, o.camera_height, o.intrinsics)
                if k == 0:
                    seconds.append(time.perf_counter() - t)
                scores[k].setdefault(o.camera_height, []).append(
                    object_scores(pred, o.instances, structure)
                )
    print(f"model {args.model}, scenes {seeds[0]}..{seeds[-1]} ({len(seeds)}), version 2")
    for p, sc in zip(settings, scores, strict=True):
        print(
            f"post-processing: fg {p.fg_threshold:g}, boundary {p.boundary_threshold:g}, "
            f"min seed {p.min_seed_pixels} px"
        )
        print(
            "camera | frames | GT masks | predictions | mean best IoU | recall@0.5 | precision@0.5"
        )
        for h in sorted(sc, reverse=True):
            s = asdict(pool_scores(sc[h]))
            print(
                f"{h:.1f} m  | {len(sc[h]):6d} | {s['num_gt']:8d} | {s['num_pred']:11d} | "
                f"{s['mean_best_iou']:13.3f} | {s['recall']:10.3f} | {s['precision']:13.3f}"
            )
    ms = np.array(seconds[1:] or seconds) * 1e3  # the first call allocates OpenCV buffers
    print(
        f"time per {frames[0].depth.shape[1]}x{frames[0].depth.shape[0]} frame, one thread: "
        f"p50 {np.percentile(ms, 50):.1f} ms, p90 {np.percentile(ms, 90):.1f} ms"
    )


if __name__ == "__main__":
    main()
