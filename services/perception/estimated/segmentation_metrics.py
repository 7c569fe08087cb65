"""Instance-segmentation quality of predicted vs ground-truth label images.

Both images are int label images of the same shape (0 = no instance). All pixel work is one
joint histogram (np.bincount over label pairs); the per-instance work is on the small
(G, P) overlap matrix.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np


def joint_histogram(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixel counts of every (label in a, label in b) pair of two same-shape label images.

    Returns labels_a (P,), labels_b (Q,) sorted, 0 included when present, and counts (P, Q)
    int64 with counts[i, j] = #pixels labelled labels_a[i] in a and labels_b[j] in b.
    """
    if a.shape != b.shape:
        raise ValueError(f"label images differ in shape: {a.shape} vs {b.shape}")
    la, ia = np.unique(a.ravel(), return_inverse=True)
    lb, ib = np.unique(b.ravel(), return_inverse=True)
    counts = np.bincount(ia * lb.size + ib, minlength=la.size * lb.size)
    return la, lb, counts.reshape(la.size, lb.size).astype(np.int64)


@dataclass(frozen=True)
class SegmentationScores:
    mean_best_iou: float  # mean over GT instances of the best IoU with any prediction
    recall: float  # fraction of GT instances with a prediction at IoU >= threshold
    precision: float  # fraction of scored predictions with a GT instance at IoU >= threshold
    num_gt: int
    num_pred: int  # scored predictions (those not lying mostly on ignored ids)


def segmentation_scores(
    pred: np.ndarray,
    gt: np.ndarray,
    ignore_ids: Iterable[int] = (),
    iou_threshold: float = 0.5,
) -> SegmentationScores:
    """Mean best IoU, recall@t and precision@t of a predicted instance image against GT.

    GT id 0 and `ignore_ids` (e.g. walls and floor) are not instances to find. A prediction
    whose pixels lie mostly (> half) on ignored ids segments something that is not scored and
    is left out of precision; one lying on GT 0 is a false positive. At a threshold >= 0.5 a
    mask can overlap at most one other mask at that IoU, so no one-to-one assignment is needed.
    Empty denominators give nan.
    """
    lg, lp, inter = joint_histogram(gt, pred)
    area_g = inter.sum(axis=1)  # (G,)
    area_p = inter.sum(axis=0)  # (P,)
    ignored = np.isin(lg, np.fromiter(ignore_ids, np.int64, -1))  # (G,)
    is_gt = (lg != 0) & ~ignored
    is_pred = lp != 0
    iou = inter / (area_g[:, None] + area_p[None, :] - inter)  # (G, P), union > 0 everywhere
    iou = iou[np.ix_(is_gt, is_pred)]
    on_ignored = inter[ignored][:, is_pred].sum(axis=0) * 2 > area_p[is_pred]  # (P',)
    best_for_gt = iou.max(axis=1, initial=0.0)  # (G',)
    best_for_pred = iou.max(axis=0, initial=0.0)[~on_ignored]  # (P'',)

    def mean(x: np.ndarray) -> float:
        return float(x.mean()) if x.size else float("nan")

    return SegmentationScores(
        mean_best_iou=mean(best_for_gt),
        recall=mean(best_for_gt >= iou_threshold),
        precision=mean(best_for_pred >= iou_threshold),
        num_gt=int(best_for_gt.size),
        num_pred=int(best_for_pred.size),
    )
