"""The shipped segmenter on validation frames (both camera heights) of two scenes: recall and
precision at IoU 0.5 just under what the shipped model and post-processing score there (1.3 m:
0.654 / 0.593, 0.4 m: 0.673 / 0.606), so a worse model or post-processing fails here (the
half-resolution model before it scored 0.570 / 0.639 and 0.479 / 0.584)."""

from __future__ import annotations

import json

import pytest

from services.perception.estimated.segmentation import Segmenter
from services.perception.estimated.segmentation_metrics import object_scores, pool_scores
from shared.launcher import REPO

MODEL = REPO / "weights" / "seg" / "segmenter.onnx"
FLOOR = {1.3: (0.63, 0.57), 0.4: (0.65, 0.58)}  # (recall, precision) at IoU 0.5


@pytest.mark.timeout(300)
def test_shipped_segmenter_on_validation_frames():
    from training.segmentation import RECORD_FILE, SegConfig, scene_observations

    fields = json.loads((MODEL.parent / RECORD_FILE).read_text())["config"]
    cfg = SegConfig(**{**fields, "widths": tuple(fields["widths"])})
    seg = Segmenter(MODEL)
    scores: dict[float, list] = {}
    for seed in (900, 901):
        frames, structure = scene_observations(seed, cfg)
        for o in frames:
            pred = seg(o.rgb, o.depth, o.camera_height, o.intrinsics)
            scores.setdefault(round(o.camera_height, 1), []).append(
                object_scores(pred, o.instances, structure)
            )
    for height, (recall, precision) in FLOOR.items():
        s = pool_scores(scores[height])
        assert s.recall >= recall and s.precision >= precision, (height, s)
