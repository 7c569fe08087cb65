"""RootSIFT extraction, mutual ratio-test matching and essential-matrix verification."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.estimated.features import (
    extract_rootsift,
    match_descriptors,
    rootsift,
    verify_essential,
)
from services.perception.estimated.synthetic import (
    default_intrinsics,
    make_texture,
    two_view_points,
)

K = default_intrinsics()


def test_rootsift_is_the_sqrt_of_the_l1_normalised_descriptor():
    d = np.zeros((2, 128), np.float32)
    d[0, :2] = [1, 3]
    d[1, 5] = 7
    r = rootsift(d)
    assert r[0, :2] == pytest.approx([0.5, np.sqrt(0.75)])
    assert r[1, 5] == pytest.approx(1.0) and r[1].sum() == pytest.approx(1.0)
    # Unit L2 norm: Euclidean matching on RootSIFT is the Hellinger distance.
    assert np.linalg.norm(r, axis=1) == pytest.approx([1.0, 1.0])


def test_extraction_respects_the_mask_and_threshold():
    img = make_texture((240, 320), np.random.default_rng(0))
    full = extract_rootsift(img)
    assert len(full) > 200 and full.descriptors.shape == (len(full), 128)
    assert np.all(full.descriptors >= 0)
    mask = np.zeros(img.shape, np.uint8)
    mask[:, :160] = 1
    left = extract_rootsift(img, mask=mask)
    assert 0 < len(left) < len(full) and left.keypoints[:, 0].max() < 160
    assert len(extract_rootsift(img, contrast_threshold=0.01)) > len(full)
    assert len(extract_rootsift(np.full((240, 320), 90, np.uint8))) == 0


def _unit(*idx: int) -> np.ndarray:
    v = np.zeros(128, np.float32)
    v[list(idx)] = 1
    return v / np.linalg.norm(v)


def test_ratio_test_and_mutual_check():
    b = np.stack([_unit(0), _unit(1), _unit(2), _unit(3)])
    a = np.stack(
        [
            _unit(0) + 0.05 * _unit(10),  # clear match of b0
            _unit(1),  # exact match of b1
            _unit(2, 3),  # equidistant to b2 and b3: fails the ratio test
            _unit(0) + 0.2 * _unit(11),  # also nearest to b0, but b0 prefers a0: not mutual
        ]
    )
    assert match_descriptors(a, b).tolist() == [[0, 0], [1, 1]]
    assert match_descriptors(a, b, mutual=False).tolist() == [[0, 0], [1, 1], [3, 0]]
    assert match_descriptors(a, b[:1]).tolist() == [[0, 0]]  # one candidate: no ratio test
    assert match_descriptors(a[:0], b).shape == (0, 2)


def test_essential_verification_flags_outliers():
    rng = np.random.default_rng(1)
    p1, p2 = two_view_points(rng, 200, 0.2, (0.4, 0.1, 0.0), K)
    p2[:20] = rng.uniform([0, 0], [320, 240], size=(20, 2))  # 20 gross outliers
    ver = verify_essential(p1, p2, K)
    assert ver.essential is not None and ver.essential.shape == (3, 3)
    assert ver.inliers[20:].mean() > 0.95 and ver.inliers[:20].sum() <= 2
    few = verify_essential(p1[:4], p2[:4], K)
    assert few.essential is None and few.num_inliers == 0 and few.inliers.shape == (4,)
