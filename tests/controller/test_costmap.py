"""Costmap golden numbers on a hand-built frame, and agreement of the three costmap paths."""

import numpy as np
import pytest

from services.controller import costmap as cm
from training.dataset import TensorData, pack_sample
from training.synthetic import make_synthetic

R = np.sqrt(0.5)
# Hand-computed: distances 2, 6, 4 min-max normalise to 0, 1, 0.5; encoding pairs use
# frequencies pi/2, pi, 2pi, 4pi; outliers encode the fixed value 1.5.
ENC_0 = [0, 1, 0, 1, 0, 1, 0, 1]
ENC_1 = [1, 0, 0, -1, 0, 1, 0, 1]
ENC_HALF = [R, R, 1, 0, 0, -1, 0, 1]
ENC_OUTLIER = [R, -R, -1, 0, 0, -1, 0, 1]
OUTLIER = 1000.0


def hand_frame() -> tuple[np.ndarray, list[float]]:
    """5 masks on a 4x6 frame: A and B overlap at (1, 2); C valid; D unmatched (outlier value); E unreachable (inf)."""
    m = np.zeros((5, 4, 6), dtype=bool)
    m[0, 0:2, 0:3] = True  # A, d=2 (nearest)
    m[1, 1:3, 2:4] = True  # B, d=6 (farthest), overlaps A at row 1, col 2
    m[2, 3, 0:2] = True  # C, d=4
    m[3, 0, 5] = True  # D, unmatched: planner gives the outlier value
    m[4, 3, 5] = True  # E, unreachable: infinite distance
    return m, [2.0, 6.0, 4.0, OUTLIER, np.inf]


def test_golden_hand_frame():
    masks, dist = hand_frame()
    c = cm.build_costmap(None, [10, 11, 12, 13, 14], dist, OUTLIER, masks=masks)
    assert c.shape == (8, 4, 6) and c.dtype == np.float32
    px = lambda r, k: c[:, r, k]  # noqa: E731
    np.testing.assert_allclose(px(0, 0), ENC_0, atol=1e-6)  # A only
    np.testing.assert_allclose(px(2, 3), ENC_1, atol=1e-6)  # B only
    np.testing.assert_allclose(px(1, 2), np.add(ENC_0, ENC_1), atol=1e-6)  # A + B overlap
    np.testing.assert_allclose(px(3, 0), ENC_HALF, atol=1e-6)  # C
    np.testing.assert_allclose(px(0, 5), ENC_OUTLIER, atol=1e-6)  # D unmatched
    np.testing.assert_allclose(px(3, 5), ENC_OUTLIER, atol=1e-6)  # E unreachable
    np.testing.assert_array_equal(px(2, 5), np.zeros(8))  # uncovered
    assert np.count_nonzero(np.abs(c).sum(0)) == 6 + 4 - 1 + 2 + 1 + 1


def test_id_image_matches_masks_and_skips_unlisted_ids():
    masks, dist = hand_frame()
    ids = np.zeros((4, 6), dtype=np.int32)
    for k in (1, 0, 2, 3, 4):  # B under A: the id image keeps A at the overlap
        ids[masks[k]] = 10 + k
    ids[2, 5] = 1  # floor: not listed by the planner -> stays uncovered
    from_ids = cm.build_costmap(ids, [10, 11, 12, 13, 14], dist, OUTLIER)
    exclusive = masks.copy()
    exclusive[1, 1, 2] = False
    np.testing.assert_array_equal(
        from_ids, cm.build_costmap(None, [10, 11, 12, 13, 14], dist, OUTLIER, masks=exclusive)
    )
    np.testing.assert_array_equal(from_ids[:, 2, 5], np.zeros(8))


def test_id_lookup_equals_mask_product_bit_for_bit():
    """The id image's table lookup gives the mask product's exact bits (zero signs too), for
    any id dtype, unlisted and uncovered pixels, all-negative channels and exact zeros; ids the
    lookup cannot take (repeated, negative) go through the mask product."""
    rng = np.random.default_rng(3)
    for trial in range(400):
        n = int(rng.integers(1, 400))
        inst = rng.integers(0, n, (60, 80)).astype((np.int64, np.int32, np.uint16)[trial % 3])
        if trial % 4 == 0:
            inst[:, :40] = n + 5  # an id nobody lists
        ids = rng.choice(n + 10, size=min(int(rng.integers(0, 150)), n + 10), replace=False)
        enc = rng.standard_normal((ids.size, 8))
        if trial % 2:
            enc = -np.abs(enc)  # the product's sums of -0 products
        if trial % 5 == 0 and ids.size:
            enc[0, ::2] = 0.0
        product = cm.paint(cm.masks_from_ids(inst, ids), enc)
        lookup = cm.paint_ids(inst, ids, enc)
        assert lookup is not None and lookup.shape == product.shape == (8, 60, 80)
        assert lookup.tobytes() == product.tobytes(), trial
    inst = rng.integers(0, 20, (6, 8))
    assert cm.paint_ids(inst, np.array([3, 3]), np.ones((2, 8))) is None
    assert cm.paint_ids(inst, np.array([-1, 3]), np.ones((2, 8))) is None
    twice = cm.build_costmap(inst, [3, 3], [1.0, 2.0], OUTLIER)  # overlapping masks add up
    np.testing.assert_allclose(twice[:, inst == 3].T[0], np.add(ENC_0, ENC_1), atol=1e-6)


def test_all_equal_and_all_outlier():
    np.testing.assert_array_equal(cm.normalise_distances(np.array([3.0, 3.0]), OUTLIER), [0.0, 0.0])
    np.testing.assert_array_equal(
        cm.normalise_distances(np.array([OUTLIER, np.nan]), OUTLIER), [1.5, 1.5]
    )
    assert cm.build_costmap(np.zeros((60, 80), np.int32), [], [], OUTLIER).shape == (8, 60, 80)


def test_outlier_encoding_distinct_from_every_valid_distance():
    enc = cm.encode(np.linspace(0, 1, 1001))
    out = cm.encode(np.array([cm.OUTLIER_NORM]))
    assert np.min(np.linalg.norm(enc - out, axis=1)) > 0.5


def test_length_mismatch_is_an_actionable_error():
    with pytest.raises(ValueError, match="instance_ids has 2 entries but distances has 1"):
        cm.build_costmap(np.zeros((4, 4), np.int32), [1, 2], [1.0], OUTLIER)


def test_training_gather_equals_build_costmap():
    s = make_synthetic(6, seed=3)
    data = TensorData(s)
    batch = data.batch(np.arange(6))[0].numpy()
    for i in range(6):
        k = int(np.sum(~np.isnan(s.distances[i])))
        ref = cm.build_costmap(
            s.index[i].astype(np.int32),
            list(range(1, k + 1)),
            s.distances[i][:k],
            float(s.outlier[i]),
        )
        np.testing.assert_allclose(batch[i], ref, atol=1e-6)


def test_pack_sample_keeps_nearest_when_too_many():
    inst = np.arange(100, dtype=np.int32).reshape(10, 10) + 10
    idx, d = pack_sample(inst, list(range(10, 110)), list(np.arange(100.0)[::-1]))
    assert d.size == 64 and idx.max() == 64 and d.min() == 0.0
