"""RootSIFT features, mutual ratio-test matching and essential-matrix verification.

RootSIFT (Arandjelovic & Zisserman 2012): L1-normalise each SIFT descriptor, then take the
element-wise square root, so that Euclidean distance between descriptors equals the Hellinger
kernel distance of the original histograms. The plain L2 matchers then work unchanged.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

Intrinsics = tuple[float, float, float, float]  # (fx, fy, cx, cy) in pixels

DESCRIPTOR_DIM = 128


@dataclass(frozen=True)
class Features:
    """Keypoints and RootSIFT descriptors of one image."""

    keypoints: np.ndarray  # (N, 2) float32 pixel (u, v), u right, v down
    descriptors: np.ndarray  # (N, 128) float32, each row unit L2 norm (sqrt of an L1 unit)

    def __len__(self) -> int:
        return int(self.keypoints.shape[0])

    @staticmethod
    def empty() -> Features:
        return Features(np.zeros((0, 2), np.float32), np.zeros((0, DESCRIPTOR_DIM), np.float32))


@dataclass(frozen=True)
class Verification:
    """Result of the essential-matrix check of a set of correspondences."""

    essential: np.ndarray | None  # (3, 3) float64, None when it could not be estimated
    inliers: np.ndarray  # (M,) bool, one per correspondence

    @property
    def num_inliers(self) -> int:
        return int(self.inliers.sum())


def camera_matrix(intrinsics: Intrinsics) -> np.ndarray:
    """(3, 3) float64 pinhole matrix K from (fx, fy, cx, cy)."""
    fx, fy, cx, cy = intrinsics
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def to_gray(image: np.ndarray) -> np.ndarray:
    """uint8 (H, W) grey image from a grey or RGB (H, W, 3) image."""
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    if image.dtype != np.uint8:
        image = np.clip(image, 0, 255).astype(np.uint8)
    return image


def rootsift(descriptors: np.ndarray, eps: float = 1e-7) -> np.ndarray:
    """(N, 128) SIFT -> (N, 128) float32 RootSIFT (L1-normalise, then sqrt)."""
    d = descriptors.astype(np.float32)
    d /= np.abs(d).sum(axis=1, keepdims=True) + eps
    return np.sqrt(d)


def extract_rootsift(
    image: np.ndarray,
    contrast_threshold: float = 0.04,
    mask: np.ndarray | None = None,
    max_features: int = 0,
) -> Features:
    """RootSIFT keypoints of a grey (or RGB) image.

    contrast_threshold: OpenCV's SIFT contrastThreshold; 0.04 is OpenCV's default, lower finds
    more keypoints in flat synthetic renders at 2-4x the cost. mask: optional (H, W) array,
    nonzero where keypoints may be detected. max_features: 0 keeps all.
    """
    gray = to_gray(image)
    m = None if mask is None else (mask != 0).astype(np.uint8)
    # A fresh detector per call costs ~10 us and keeps concurrent callers independent.
    sift = cv2.SIFT_create(nfeatures=max_features, contrastThreshold=contrast_threshold)
    kps, desc = sift.detectAndCompute(gray, m)
    if desc is None or not kps:
        return Features.empty()
    pts = np.array([kp.pt for kp in kps], np.float32).reshape(-1, 2)
    return Features(pts, rootsift(desc))


def match_descriptors(
    desc_a: np.ndarray, desc_b: np.ndarray, ratio: float = 0.8, mutual: bool = True
) -> np.ndarray:
    """(M, 2) int64 index pairs (i in a, j in b) passing Lowe's ratio test a -> b and, with
    `mutual`, whose j's nearest neighbour in a is i again (cross check)."""
    none = np.zeros((0, 2), np.int64)
    if len(desc_a) == 0 or len(desc_b) == 0:
        return none
    bf = cv2.BFMatcher(cv2.NORM_L2)
    if len(desc_b) >= 2:
        knn = bf.knnMatch(desc_a, desc_b, k=2)
        pairs = [
            (m[0].queryIdx, m[0].trainIdx)
            for m in knn
            if len(m) == 2 and m[0].distance < ratio * m[1].distance
        ]
    else:
        # A single candidate has no second neighbour: the ratio test cannot reject it.
        pairs = [(m.queryIdx, m.trainIdx) for m in bf.match(desc_a, desc_b)]
    if not pairs:
        return none
    out = np.array(pairs, np.int64)  # (M, 2)
    if mutual:
        back = np.array([m.trainIdx for m in bf.match(desc_b, desc_a)], np.int64)  # (Nb,)
        out = out[back[out[:, 1]] == out[:, 0]]
    return out


def match_features(a: Features, b: Features, ratio: float = 0.8, mutual: bool = True) -> np.ndarray:
    """match_descriptors on two Features; (M, 2) int64 index pairs."""
    return match_descriptors(a.descriptors, b.descriptors, ratio, mutual)


def verify_essential(
    pts_a: np.ndarray,
    pts_b: np.ndarray,
    intrinsics: Intrinsics,
    threshold_px: float = 1.0,
    confidence: float = 0.999,
) -> Verification:
    """Essential matrix of (M, 2) correspondences with USAC MAGSAC++ and its inlier mask.

    Fewer than 5 correspondences (the minimal sample) or a failed estimate give no matrix and
    no inliers.
    """
    m = len(pts_a)
    if m < 5:
        return Verification(None, np.zeros(m, bool))
    e, mask = cv2.findEssentialMat(
        np.asarray(pts_a, np.float64),
        np.asarray(pts_b, np.float64),
        camera_matrix(intrinsics),
        method=cv2.USAC_MAGSAC,
        prob=confidence,
        threshold=threshold_px,
    )
    if e is None or mask is None or e.shape[0] < 3:
        return Verification(None, np.zeros(m, bool))
    # Some solvers stack several candidate solutions (3k, 3); USAC returns its best first.
    return Verification(e[:3].astype(np.float64), mask.ravel().astype(bool))


def matched_points(
    a: Features, b: Features, pairs: np.ndarray | Sequence[tuple[int, int]]
) -> tuple[np.ndarray, np.ndarray]:
    """The (M, 2) keypoint coordinates in a and in b of (M, 2) index pairs."""
    p = np.asarray(pairs, np.int64).reshape(-1, 2)
    return a.keypoints[p[:, 0]], b.keypoints[p[:, 1]]


def verified_matches(
    a: Features,
    b: Features,
    intrinsics: Intrinsics,
    ratio: float = 0.8,
    threshold_px: float = 1.0,
) -> tuple[np.ndarray, Verification]:
    """Match a to b and verify geometrically: the (M, 2) candidate pairs and their check.
    `pairs[verification.inliers]` are the verified matches."""
    pairs = match_features(a, b, ratio)
    pa, pb = matched_points(a, b, pairs)
    return pairs, verify_essential(pa, pb, intrinsics, threshold_px)
