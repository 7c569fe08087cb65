"""Mask-to-mask association between two images from verified feature matches, and its
precision / recall against ground-truth instance ids.

As in ObjectReact's matcher: the score of a mask pair (a in image A, b in image B) is the
number of verified matches whose keypoint in A lies in a and whose keypoint in B lies in b;
each mask of A is associated to its best-scoring mask of B when that score reaches a minimum.

Between teach images, whose depth and poses the teach run records, a mask's pixels can also
be carried into the other image directly (`associate_by_depth`): every mask gets hundreds of
correspondences instead of the few keypoints that happen to lie on it.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from services.perception.estimated.segmentation_metrics import joint_histogram

MIN_DEPTH = 0.05  # metres: nearer depth readings are no reading


@dataclass(frozen=True)
class MaskAssociation:
    label_a: int
    label_b: int
    score: int  # verified matches landing in both masks


def _labels_at(masks: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(M,) labels of `masks` (H, W) under (M, 2) sub-pixel (u, v) points (nearest pixel)."""
    h, w = masks.shape
    u = np.clip(np.rint(pts[:, 0]).astype(np.int64), 0, w - 1)
    v = np.clip(np.rint(pts[:, 1]).astype(np.int64), 0, h - 1)
    return masks[v, u]


def pair_scores(
    masks_a: np.ndarray, masks_b: np.ndarray, pts_a: np.ndarray, pts_b: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Score matrix of all mask pairs.

    masks_*: (H, W) int label images, 0 = no mask. pts_*: (M, 2) pixel (u, v) of the M
    verified matches in A and in B. Returns labels_a (P,), labels_b (Q,) (sorted, nonzero,
    every mask of the image) and scores (P, Q) int64.
    """
    la = np.unique(masks_a)
    lb = np.unique(masks_b)
    la, lb = la[la != 0], lb[lb != 0]
    pa = np.asarray(pts_a, np.float64).reshape(-1, 2)
    pb = np.asarray(pts_b, np.float64).reshape(-1, 2)
    if len(pa) != len(pb):
        raise ValueError(f"{len(pa)} points in A but {len(pb)} in B")
    ma, mb = _labels_at(masks_a, pa), _labels_at(masks_b, pb)
    both = (ma != 0) & (mb != 0)
    ia = np.searchsorted(la, ma[both])
    ib = np.searchsorted(lb, mb[both])
    scores = np.bincount(ia * lb.size + ib, minlength=la.size * lb.size)
    return la, lb, scores.reshape(la.size, lb.size).astype(np.int64)


def associate_masks(
    masks_a: np.ndarray,
    masks_b: np.ndarray,
    pts_a: np.ndarray,
    pts_b: np.ndarray,
    min_score: int = 1,
    mutual: bool = False,
) -> list[MaskAssociation]:
    """Each mask of A with its best-scoring mask of B (score >= min_score), by label_a.
    Ties go to the smaller label_b, so the result does not depend on match order. `mutual`:
    only pairs that are also the best mask of A for their mask of B, so a merged or split
    mask that only half agrees with its partner is left out rather than joined to the wrong
    object."""
    la, lb, scores = pair_scores(masks_a, masks_b, pts_a, pts_b)
    if la.size == 0 or lb.size == 0:
        return []
    best = scores.argmax(axis=1)  # (P,) first maximum = smallest label among ties
    top = scores[np.arange(la.size), best]
    keep = top >= max(min_score, 1)
    if mutual:
        keep &= scores.argmax(axis=0)[best] == np.arange(la.size)
    return [MaskAssociation(int(la[i]), int(lb[best[i]]), int(top[i])) for i in np.nonzero(keep)[0]]


def _camera_points(
    depth: np.ndarray, pose: Sequence[float], intrinsics, camera_height: float, step: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows, columns (every `step`-th pixel with a usable depth) and their (M, 3) world points,
    in the builder's camera conventions (z-depth; pose (x, y, yaw); camera at camera_height)."""
    fx, fy, cx, cy = (float(k) for k in intrinsics)
    h, w = depth.shape
    vv, uu = np.mgrid[0:h:step, 0:w:step]
    d = depth[vv, uu].astype(np.float64)
    ok = np.isfinite(d) & (d > MIN_DEPTH)
    v, u, d = vv[ok], uu[ok], d[ok]
    left = -(u - cx) * d / fx
    up = camera_height - (v - cy) * d / fy
    x, y, yaw = (float(p) for p in pose)
    c, s = np.cos(yaw), np.sin(yaw)
    return v, u, np.stack([x + d * c - left * s, y + d * s + left * c, up], axis=1)


def _seen_at(
    points: np.ndarray, depth: np.ndarray, pose, intrinsics, camera_height: float, tol: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where (M, 3) world points land in an image taken at `pose`: (visible, rows, columns).
    Visible: in front, inside the image, and not hidden (the image's own depth there agrees
    within `tol` of the point's depth, relative, at least `tol` metres)."""
    fx, fy, cx, cy = (float(k) for k in intrinsics)
    h, w = depth.shape
    x, y, yaw = (float(p) for p in pose)
    c, s = np.cos(yaw), np.sin(yaw)
    dx, dy = points[:, 0] - x, points[:, 1] - y
    fwd = c * dx + s * dy
    left = -s * dx + c * dy
    ahead = fwd > MIN_DEPTH
    safe = np.where(ahead, fwd, 1.0)
    u = np.rint(cx - left * fx / safe)
    v = np.rint(cy - (points[:, 2] - camera_height) * fy / safe)
    visible = ahead & (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
    ui = np.where(visible, u, 0).astype(np.int64)
    vi = np.where(visible, v, 0).astype(np.int64)
    there = depth[vi, ui].astype(np.float64)
    visible &= np.abs(there - fwd) <= tol * np.maximum(fwd, 1.0)
    return visible, vi, ui


# reprojected_nodes: map nodes within this range of the robot, depth agreement (relative)
REPROJECT_RANGE_M = 5.0
REPROJECT_TOL = 0.2


def reprojected_nodes(
    topo,
    labels: np.ndarray,
    depth: np.ndarray,
    pose: Sequence[float],
    intrinsics,
    camera_height: float,
    max_range: float = REPROJECT_RANGE_M,
    tol: float = REPROJECT_TOL,
) -> dict[int, int]:
    """Frame label -> map node, by geometry instead of appearance: every map node's 3-D point
    within `max_range` of the robot is projected into the frame from `pose`; where it lands
    in a mask and the frame's depth there agrees within `tol` (relative, at least `tol`
    metres), it votes for its object. Each mask takes the object with the most votes (ties:
    the smaller id) and, of that object's nodes that landed in it, the nearest to the robot.
    A robot turned back along the teach run sees the other side of what the map holds, so
    no feature matches, but the walls and objects are where the map put them."""
    pts = np.asarray(topo.node_point, np.float64)
    if pts.size == 0:
        return {}
    x, y = float(pose[0]), float(pose[1])
    dist = np.hypot(pts[:, 0] - x, pts[:, 1] - y)
    near = np.flatnonzero(dist <= max_range)
    if near.size == 0:
        return {}
    visible, v, u = _seen_at(pts[near], depth, pose, intrinsics, camera_height, tol)
    label = labels[v, u]
    hit = visible & (label != 0)
    if not hit.any():
        return {}
    nodes, label = near[hit], label[hit]
    objects = np.asarray(topo.node_instance)[nodes]
    out: dict[int, int] = {}
    for lab in np.unique(label).tolist():
        here = label == lab
        objs, votes = np.unique(objects[here], return_counts=True)
        obj = objs[int(np.argmax(votes))]
        cand = nodes[here & (objects == obj)]
        out[int(lab)] = int(cand[int(np.argmin(dist[cand]))])
    return out


@dataclass(frozen=True)
class View:
    """One teach image as the depth association reads it."""

    masks: np.ndarray  # (H, W) int labels, 0 = none
    depth: np.ndarray  # (H, W) z-depth, metres
    pose: Sequence[float]  # camera (x, y, yaw) in the world


def reprojected_scores(
    a: View, b: View, intrinsics, camera_height: float, step: int = 2, tol: float = 0.05
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Score matrix of all mask pairs from the teach run's depth and poses: every `step`-th
    pixel of A's masks is back-projected with A's depth and pose and projected into B; the
    score of (a, b) is the number of a's points that B sees (not hidden there) inside b.
    Returns labels_a (P,), labels_b (Q,) (sorted, nonzero), scores (P, Q) int64 and each
    mask of A's points that B sees at all (P,) int64."""
    la = np.unique(a.masks)
    lb = np.unique(b.masks)
    la, lb = la[la != 0], lb[lb != 0]
    empty = np.zeros((la.size, lb.size), np.int64)
    if la.size == 0 or lb.size == 0:
        return la, lb, empty, np.zeros(la.size, np.int64)
    v, u, world = _camera_points(a.depth, a.pose, intrinsics, camera_height, step)
    label_a = a.masks[v, u]
    inside = label_a != 0
    label_a, world = label_a[inside], world[inside]
    visible, vb, ub = _seen_at(world, b.depth, b.pose, intrinsics, camera_height, tol)
    label_b = b.masks[vb, ub]
    ia = np.searchsorted(la, label_a)
    seen = np.bincount(ia[visible], minlength=la.size).astype(np.int64)
    both = visible & (label_b != 0)
    ib = np.searchsorted(lb, label_b[both])
    scores = np.bincount(ia[both] * lb.size + ib, minlength=la.size * lb.size)
    return la, lb, scores.reshape(la.size, lb.size).astype(np.int64), seen


def associate_by_depth(
    a: View,
    b: View,
    intrinsics,
    camera_height: float,
    min_points: int = 3,
    min_share: float = 0.5,
    step: int = 2,
    tol: float = 0.05,
) -> list[MaskAssociation]:
    """Mutual-best mask pairs of two teach images by reprojection (`reprojected_scores`):
    a's best mask of B must hold at least `min_points` of a's points and `min_share` of those
    B sees, and a must be that mask's best of A. Ties go to the smaller label."""
    la, lb, scores, seen = reprojected_scores(a, b, intrinsics, camera_height, step, tol)
    if la.size == 0 or lb.size == 0:
        return []
    best = scores.argmax(axis=1)
    top = scores[np.arange(la.size), best]
    keep = (top >= max(min_points, 1)) & (top >= min_share * seen)
    keep &= scores.argmax(axis=0)[best] == np.arange(la.size)
    return [MaskAssociation(int(la[i]), int(lb[best[i]]), int(top[i])) for i in np.nonzero(keep)[0]]


def majority_labels(est: np.ndarray, gt: np.ndarray) -> dict[int, int]:
    """GT id covering most pixels of each nonzero estimated mask (ties: smaller id)."""
    le, lg, counts = joint_histogram(est, gt)
    best = lg[counts.argmax(axis=1)]
    return {int(e): int(g) for e, g in zip(le, best, strict=True) if e != 0}


@dataclass(frozen=True)
class AssociationScores:
    num_edges: int  # scored associations
    num_correct: int  # of those, both masks carry the same GT instance id
    num_true: int  # masks of A whose GT instance id also labels some mask of B

    @property
    def precision(self) -> float:
        return self.num_correct / self.num_edges if self.num_edges else float("nan")

    @property
    def recall(self) -> float:
        return self.num_correct / self.num_true if self.num_true else float("nan")


def association_scores(
    associations: Sequence[MaskAssociation],
    est_a: np.ndarray,
    gt_a: np.ndarray,
    est_b: np.ndarray,
    gt_b: np.ndarray,
    ignore_ids: Iterable[int] = (),
) -> AssociationScores:
    """Precision and recall of mask associations against GT instance images.

    Each estimated mask takes the majority GT id of its pixels. GT 0 means "no object": an
    edge from or to such a mask is wrong and it is never a true pair. Masks of A labelled
    with an `ignore_ids` id (structure) are not scored at all: their edges are left out and
    they are not true pairs. Since each mask of A has one edge at most, the true pairs are
    counted per mask of A, which keeps recall <= 1 when B over-segments an object.
    Counts add up over image pairs (sum the fields, then divide).
    """
    ga, gb = majority_labels(est_a, gt_a), majority_labels(est_b, gt_b)
    skip = set(ignore_ids)
    in_b = {g for g in gb.values() if g != 0 and g not in skip}
    edges = correct = 0
    for a in associations:
        g = ga.get(a.label_a, 0)
        if g in skip:
            continue
        edges += 1
        correct += int(g != 0 and gb.get(a.label_b, 0) == g)
    true = sum(1 for g in ga.values() if g in in_b)
    return AssociationScores(edges, correct, true)
