"""Instance-segmentation quality of predicted vs ground-truth label images.

Both images are int label images of the same shape (0 = no instance). All pixel work is one
joint histogram (np.bincount over label pairs); the per-instance work is on the small
(G, P) overlap matrix.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from shared.conventions import MIN_MASK_PIXELS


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


def object_scores(
    pred: np.ndarray,
    instances: np.ndarray,
    structure_ids: Iterable[int],
    min_pixels: int = MIN_MASK_PIXELS,
    iou_threshold: float = 0.5,
) -> SegmentationScores:
    """`segmentation_scores` against a simulator instance image: structure (floor, ceiling)
    becomes GT 0, so a prediction on it is a false positive; GT masks under `min_pixels` (too
    small to be a map node) are ignored, neither to find nor counted against a prediction."""
    gt = np.where(np.isin(instances, np.fromiter(structure_ids, np.int64, -1)), 0, instances)
    ids, counts = np.unique(gt, return_counts=True)
    tiny = ids[(ids != 0) & (counts < min_pixels)]
    return segmentation_scores(pred, gt, ignore_ids=tiny.tolist(), iou_threshold=iou_threshold)


def pool_scores(scores: Iterable[SegmentationScores]) -> SegmentationScores:
    """Scores of many frames as one set: every GT instance and every prediction weighs the
    same, however many a frame holds (frames without any contribute nothing)."""
    s = list(scores)
    n_gt = sum(x.num_gt for x in s)
    n_pred = sum(x.num_pred for x in s)

    def wmean(values: list[float], weights: list[int], total: int) -> float:
        if total == 0:
            return float("nan")
        return float(sum(v * w for v, w in zip(values, weights, strict=True) if w) / total)

    gt_w, pred_w = [x.num_gt for x in s], [x.num_pred for x in s]
    return SegmentationScores(
        mean_best_iou=wmean([x.mean_best_iou for x in s], gt_w, n_gt),
        recall=wmean([x.recall for x in s], gt_w, n_gt),
        precision=wmean([x.precision for x in s], pred_w, n_pred),
        num_gt=n_gt,
        num_pred=n_pred,
    )
