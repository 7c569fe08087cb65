"""The torch-free side of the learned segmenter: input encoding, post-processing of the two
maps into instances, input checks, and the pooled metrics used to score it."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.estimated.segmentation import (
    DEPTH_MAX,
    IN_CHANNELS,
    INPUT_SHAPE,
    PostProcess,
    Segmenter,
    height_above_floor,
    instances_from_maps,
    preprocess,
)
from services.perception.estimated.segmentation_metrics import (
    SegmentationScores,
    object_scores,
    pool_scores,
    segmentation_scores,
)

K = (92.376, 92.376, 159.5, 119.5)  # the simulator's 320x240, 120 deg camera


def two_touching_squares() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """GT (60, 80) with squares 1 and 2 side by side, and confident logits for it: foreground
    on both, boundary on the 2-px band where they touch (plus their outlines)."""
    gt = np.zeros((60, 80), np.int32)
    gt[10:40, 10:30] = 1
    gt[10:40, 30:50] = 2
    fg = np.where(gt > 0, 6.0, -6.0).astype(np.float32)
    bd = np.full_like(fg, -6.0)
    bd[10:40, 29:31] = 6.0  # the line between them
    bd[10, 10:50] = bd[39, 10:50] = 6.0
    bd[10:40, 10] = bd[10:40, 49] = 6.0
    return gt, fg, bd


def test_two_touching_squares_come_back_as_two_instances():
    gt, fg, bd = two_touching_squares()
    pred = instances_from_maps(fg, bd)
    assert pred.dtype == np.int32
    s = segmentation_scores(pred, gt)
    assert s.num_pred == 2, np.unique(pred)
    assert s.recall == 1.0
    assert s.mean_best_iou > 0.9, s  # the boundary band is grown back over
    # without the boundary head the squares are one component: the boundary is what splits
    merged = instances_from_maps(fg, np.full_like(bd, -6.0))
    assert segmentation_scores(merged, gt).num_pred == 1


def test_labels_are_upsampled_to_the_camera_resolution():
    gt, fg, bd = two_touching_squares()
    pred = instances_from_maps(fg, bd, out_shape=(120, 160))
    assert pred.shape == (120, 160)
    big_gt = np.repeat(np.repeat(gt, 2, axis=0), 2, axis=1)
    assert segmentation_scores(pred, big_gt).mean_best_iou > 0.9


def test_tiny_seeds_are_dropped_and_growth_stays_on_the_foreground():
    fg = np.full((30, 40), -6.0, np.float32)
    fg[5, 5] = 6.0  # one pixel: below min_seed_pixels
    fg[10:20, 10:20] = 6.0
    fg[10:20, 25:35] = 6.0  # a second square, a background gap away
    bd = np.full_like(fg, -6.0)
    bd[10:20, 25:35] = 6.0  # all boundary: no seed of its own; growth must not jump the gap
    pred = instances_from_maps(fg, bd, params=PostProcess(min_seed_pixels=4))
    assert pred[5, 5] == 0
    assert set(np.unique(pred[10:20, 10:20])) == {1}
    assert not pred[:, 21:].any()


def test_height_channel_of_a_flat_floor_is_zero():
    h, (_, fy, _, cy) = 0.4, K
    v = np.arange(240, dtype=np.float32)[:, None]
    below = v > cy + 1
    depth = np.where(below, h * fy / np.maximum(v - cy, 1e-3), 5.0) * np.ones((1, 320))
    depth = depth.astype(np.float32)
    up = height_above_floor(depth, h, K)
    assert np.abs(up[below[:, 0]]).max() < 1e-4
    x = preprocess(np.zeros((240, 320, 3), np.uint8), depth, h, K)
    assert x.shape == (IN_CHANNELS, *INPUT_SHAPE)
    assert x.dtype == np.float32
    assert np.all((x[3] >= 0) & (x[3] <= 1)) and np.all((x[4] >= 0) & (x[4] <= 1))
    # far depth saturates at DEPTH_MAX instead of growing without bound
    x_far = preprocess(np.zeros((240, 320, 3), np.uint8), depth * 0 + 3 * DEPTH_MAX, h, K)
    assert float(x_far[3].min()) == 1.0


@pytest.mark.parametrize(
    ("rgb", "depth", "height", "needle"),
    [
        (np.zeros((240, 320, 3), np.float64), np.ones((240, 320), np.float32), 0.4, "float64"),
        (np.zeros((240, 320), np.uint8), np.ones((240, 320), np.float32), 0.4, "(240, 320)"),
        (np.zeros((240, 320, 4), np.uint8), np.ones((240, 320), np.float32), 0.4, "(240, 320, 4)"),
        (np.zeros((240, 320, 3), np.uint8), np.ones((240, 320), np.float64), 0.4, "float64"),
        (np.zeros((240, 320, 3), np.uint8), np.ones((120, 160), np.float32), 0.4, "(120, 160)"),
        (np.zeros((240, 320, 3), np.uint8), np.ones((240, 320), np.float32), -1.0, "-1.0"),
    ],
)
def test_bad_frames_are_refused_naming_the_value(rgb, depth, height, needle):
    with pytest.raises(ValueError, match=r"rgb|depth|camera_height") as e:
        preprocess(rgb, depth, height, K)
    assert needle in str(e.value)


def test_bad_maps_and_settings_are_refused():
    with pytest.raises(ValueError, match=r"\(60, 80\) and \(60, 81\)"):
        instances_from_maps(np.zeros((60, 80), np.float32), np.zeros((60, 81), np.float32))
    with pytest.raises(ValueError, match="fg_threshold=1.5"):
        PostProcess(fg_threshold=1.5)
    with pytest.raises(FileNotFoundError, match="train seg"):
        Segmenter("/nonexistent/segmenter.onnx")


def test_object_scores_treat_structure_as_background_and_ignore_tiny_masks():
    inst = np.ones((20, 20), np.int32)  # floor everywhere
    inst[2:8, 2:8] = 10  # a 36 px object
    inst[15:17, 15:17] = 11  # a 4 px object: ignored
    pred = np.zeros_like(inst)
    pred[2:8, 2:8] = 1  # finds the object
    pred[10:14, 0:4] = 2  # a mask on the floor: a false positive
    pred[15:17, 15:17] = 3  # on the ignored object: not counted
    s = object_scores(pred, inst, structure_ids=(0, 1, 3))
    assert (s.num_gt, s.num_pred) == (1, 2)
    assert s.recall == 1.0
    assert s.precision == 0.5


def test_pool_scores_weigh_every_instance_the_same():
    a = SegmentationScores(1.0, 1.0, 1.0, num_gt=1, num_pred=1)
    b = SegmentationScores(0.25, 0.0, 0.5, num_gt=3, num_pred=2)
    empty = SegmentationScores(float("nan"), float("nan"), float("nan"), 0, 0)
    p = pool_scores([a, b, empty])
    assert (p.num_gt, p.num_pred) == (4, 3)
    assert p.mean_best_iou == pytest.approx((1.0 + 3 * 0.25) / 4)
    assert p.recall == pytest.approx(0.25)
    assert p.precision == pytest.approx(2 / 3)
