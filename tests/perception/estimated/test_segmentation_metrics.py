"""Segmentation metrics on hand-made label images with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.estimated.segmentation_metrics import joint_histogram, segmentation_scores

# GT: instances 1 (6 px), 2 (4 px), 3 (2 px); 5 is structure (a wall row); 0 is nothing.
GT = np.array(
    [
        [1, 1, 1, 0, 2, 2],
        [1, 1, 1, 0, 2, 2],
        [5, 5, 5, 5, 5, 5],
        [3, 3, 0, 0, 0, 0],
    ],
    np.int32,
)
# Pred: 7 inside GT 1 (IoU 4/6), 9 == GT 2 (IoU 1), 8 == the wall, 4 on nothing; GT 3 missed.
PRED = np.array(
    [
        [7, 7, 0, 0, 9, 9],
        [7, 7, 0, 0, 9, 9],
        [8, 8, 8, 8, 8, 8],
        [0, 0, 0, 0, 4, 4],
    ],
    np.int32,
)


def test_joint_histogram_counts_label_pairs():
    la, lb, counts = joint_histogram(GT, PRED)
    assert la.tolist() == [0, 1, 2, 3, 5] and lb.tolist() == [0, 4, 7, 8, 9]
    assert counts.sum() == GT.size
    assert counts[1].tolist() == [2, 0, 4, 0, 0]  # GT 1: 2 px unpredicted, 4 px in pred 7
    assert counts[0].tolist() == [4, 2, 0, 0, 0]
    with pytest.raises(ValueError, match="shape"):
        joint_histogram(GT, PRED[:, :5])


def test_scores_with_structure_ignored():
    s = segmentation_scores(PRED, GT, ignore_ids=[5])
    assert (s.num_gt, s.num_pred) == (3, 3)  # the wall prediction is not scored
    assert s.mean_best_iou == pytest.approx((2 / 3 + 1 + 0) / 3)
    assert s.recall == pytest.approx(2 / 3)
    assert s.precision == pytest.approx(2 / 3)  # 7 and 9 match; 4 is a false positive


def test_scores_with_structure_counted():
    s = segmentation_scores(PRED, GT)
    assert (s.num_gt, s.num_pred) == (4, 4)
    assert s.mean_best_iou == pytest.approx((2 / 3 + 1 + 0 + 1) / 4)
    assert s.recall == pytest.approx(3 / 4)
    assert s.precision == pytest.approx(3 / 4)


def test_threshold_is_inclusive_and_configurable():
    s = segmentation_scores(PRED, GT, ignore_ids=[5], iou_threshold=0.7)
    assert s.recall == pytest.approx(1 / 3) and s.precision == pytest.approx(1 / 3)
    half = PRED.copy()
    half[0:2, 0:2] = 0
    half[0:2, 0:3] = [[7, 7, 7], [0, 0, 0]]  # 3 px of GT 1's 6: IoU exactly 0.5
    s = segmentation_scores(half, GT, ignore_ids=[5])
    assert s.recall == pytest.approx(2 / 3) and s.mean_best_iou == pytest.approx(0.5)


def test_a_mask_spanning_two_instances_scores_against_both():
    # One prediction covering GT 1 and GT 2 entirely (10 px + 2 background px).
    pred = np.zeros_like(GT)
    pred[0:2, :] = 1
    s = segmentation_scores(pred, GT, ignore_ids=[5])
    assert s.mean_best_iou == pytest.approx((6 / 12 + 4 / 12 + 0) / 3)
    assert s.recall == pytest.approx(1 / 3) and s.precision == pytest.approx(1.0)


def test_empty_sides_give_nan_not_errors():
    s = segmentation_scores(np.zeros_like(GT), GT, ignore_ids=[5])
    assert s.mean_best_iou == 0 and s.recall == 0 and np.isnan(s.precision)
    s = segmentation_scores(PRED, np.zeros_like(GT))
    assert np.isnan(s.recall) and s.precision == 0 and s.num_pred == 4
