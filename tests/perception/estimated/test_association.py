"""Mask association scores and its precision / recall on hand-made examples."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.estimated.association import (
    MaskAssociation,
    View,
    associate_by_depth,
    associate_masks,
    association_scores,
    majority_labels,
    pair_scores,
    reprojected_nodes,
    reprojected_scores,
)

# Image A: mask 1 on columns 0-3, mask 2 on columns 4-7, mask 3 on row 5.
MASKS_A = np.zeros((6, 8), np.int32)
MASKS_A[:5, :4], MASKS_A[:5, 4:], MASKS_A[5, :] = 1, 2, 3
# Image B: masks 10, 20, 30 in column bands, nothing (0) on the last two columns.
MASKS_B = np.zeros((6, 8), np.int32)
MASKS_B[:, :2], MASKS_B[:, 2:4], MASKS_B[:, 4:6] = 10, 20, 30

# (u, v) in A -> (u, v) in B; sub-pixel points take the nearest pixel.
MATCHES = [
    ((0, 0), (0, 0)),  # 1 -> 10
    ((1, 1), (1, 2)),  # 1 -> 10
    ((3.4, 2), (1.4, 3)),  # 1 -> 10 (u 3.4 is column 3, 1.4 is column 1)
    ((2, 4), (2.6, 4)),  # 1 -> 20 (u 2.6 is column 3)
    ((3.6, 0), (5, 0)),  # u 3.6 is column 4: 2 -> 30
    ((5, 1), (4, 1)),  # 2 -> 30
    ((6, 2), (2, 2)),  # 2 -> 20
    ((7, 3), (3, 3)),  # 2 -> 20
    ((2, 0), (7, 0)),  # 1 -> nothing in B: not counted
    ((0, 5), (0, 5)),  # 3 -> 10
]
PTS_A = np.array([a for a, _ in MATCHES], np.float32)
PTS_B = np.array([b for _, b in MATCHES], np.float32)


def test_pair_scores_count_matches_in_both_masks():
    la, lb, scores = pair_scores(MASKS_A, MASKS_B, PTS_A, PTS_B)
    assert la.tolist() == [1, 2, 3] and lb.tolist() == [10, 20, 30]
    assert scores.tolist() == [[3, 1, 0], [0, 2, 2], [1, 0, 0]]
    with pytest.raises(ValueError):
        pair_scores(MASKS_A, MASKS_B, PTS_A, PTS_B[:-1])


def test_each_mask_takes_its_best_with_ties_to_the_smaller_label():
    got = associate_masks(MASKS_A, MASKS_B, PTS_A, PTS_B, min_score=1)
    assert got == [MaskAssociation(1, 10, 3), MaskAssociation(2, 20, 2), MaskAssociation(3, 10, 1)]
    # The same matches in another order give the same answer.
    order = np.random.default_rng(0).permutation(len(PTS_A))
    assert associate_masks(MASKS_A, MASKS_B, PTS_A[order], PTS_B[order]) == got


def test_min_score_drops_weak_associations():
    got = associate_masks(MASKS_A, MASKS_B, PTS_A, PTS_B, min_score=2)
    assert [(a.label_a, a.label_b) for a in got] == [(1, 10), (2, 20)]
    assert associate_masks(MASKS_A, MASKS_B, PTS_A, PTS_B, min_score=4) == []
    assert associate_masks(MASKS_A, MASKS_B, PTS_A[:0], PTS_B[:0]) == []


# Strips (1 x 15) of five 3-pixel masks each; GT 5 is structure.
GT_A = np.array([[1, 1, 2, 2, 2, 2, 0, 0, 1, 5, 5, 5, 3, 3, 3]])
EST_A = np.array([[11, 11, 11, 12, 12, 12, 13, 13, 13, 15, 15, 15, 14, 14, 14]])
GT_B = np.array([[1, 1, 1, 2, 2, 2, 1, 1, 1, 5, 5, 5, 4, 4, 4]])
EST_B = np.array([[21, 21, 21, 22, 22, 22, 23, 23, 23, 25, 25, 25, 24, 24, 24]])
EDGES = [
    MaskAssociation(11, 21, 9),  # GT 1 -> GT 1: correct
    MaskAssociation(12, 24, 5),  # GT 2 -> GT 4: wrong
    MaskAssociation(13, 22, 5),  # mostly nothing -> GT 2: wrong
    MaskAssociation(15, 25, 5),  # wall -> wall: correct unless structure is ignored
    MaskAssociation(14, 22, 3),  # GT 3 (absent from B) -> GT 2: wrong
]


def test_majority_labels():
    assert majority_labels(EST_A, GT_A) == {11: 1, 12: 2, 13: 0, 14: 3, 15: 5}
    tie = np.array([[7, 7, 7, 7]])
    assert majority_labels(tie, np.array([[4, 4, 2, 2]])) == {7: 2}


def test_precision_recall_with_structure_ignored():
    s = association_scores(EDGES, EST_A, GT_A, EST_B, GT_B, ignore_ids=[5])
    assert (s.num_edges, s.num_correct, s.num_true) == (4, 1, 2)  # true: masks 11 and 12
    assert s.precision == pytest.approx(1 / 4) and s.recall == pytest.approx(1 / 2)


def test_precision_recall_with_structure_counted():
    s = association_scores(EDGES, EST_A, GT_A, EST_B, GT_B)
    assert (s.num_edges, s.num_correct, s.num_true) == (5, 2, 3)
    assert s.precision == pytest.approx(2 / 5) and s.recall == pytest.approx(2 / 3)


def test_over_segmented_b_keeps_recall_bounded():
    # 11 may go to either piece of GT 1 in B (21 or 23): both are right, one true pair.
    for b in (21, 23):
        s = association_scores([MaskAssociation(11, b, 1)], EST_A, GT_A, EST_B, GT_B, [5])
        assert (s.num_correct, s.num_true) == (1, 2)
    s = association_scores([], EST_A, GT_A, EST_B, GT_B)
    assert np.isnan(s.precision) and s.recall == 0


# Depth association: a wall 5 m ahead along world +x, seen by camera A at the origin and by
# camera B 0.4 m to its left (world +y), both facing +x at 1.0 m height. Each image labels
# the wall's left half (world y > 0) and right half by the world y its pixels see.
INTR = (100.0, 100.0, 31.5, 23.5)
H, W = 48, 64
HEIGHT = 1.0


def _wall_view(pose, left_label: int, right_label: int, wall_x: float = 5.0):
    x, y, _yaw = pose
    depth = np.full((H, W), wall_x - x, np.float32)
    u = np.arange(W, dtype=np.float64)
    world_y = y - (u - INTR[2]) * depth[0, 0] / INTR[0]
    labels = np.where(world_y > 0, left_label, right_label).astype(np.int32)
    return np.broadcast_to(labels, (H, W)).copy(), depth


POSE_A, POSE_B = (0.0, 0.0, 0.0), (0.0, 0.4, 0.0)


def _depth_assoc(labels_a, labels_b, depth_a, depth_b, pose_b=POSE_B, **kw):
    a, b = View(labels_a, depth_a, POSE_A), View(labels_b, depth_b, pose_b)
    return associate_by_depth(a, b, INTR, HEIGHT, **kw)


def test_depth_association_carries_each_mask_to_the_mask_seeing_the_same_surface():
    la, da = _wall_view(POSE_A, 1, 2)
    lb, db = _wall_view(POSE_B, 7, 9)
    got = {(m.label_a, m.label_b) for m in _depth_assoc(la, lb, da, db)}
    assert got == {(1, 7), (2, 9)}
    # the score counts A's points landing in B's mask: B sees about all of A's left half
    view_a, view_b = View(la, da, POSE_A), View(lb, db, POSE_B)
    _la, _lb, scores, seen = reprojected_scores(view_a, view_b, INTR, HEIGHT, 1)
    assert scores[0, 0] > 0.9 * seen[0] and scores[0, 1] == 0


def test_depth_association_joins_nothing_a_camera_does_not_see():
    la, da = _wall_view(POSE_A, 1, 2)
    lb, db = _wall_view(POSE_B, 7, 9)
    # B faces the other way: every point of A's wall is behind it
    assert _depth_assoc(la, lb, da, db, pose_b=(0.0, 0.4, np.pi)) == []
    # something 2 m in front of B hides the wall: B's depth disagrees with every point
    assert _depth_assoc(la, lb, da, np.full_like(db, 2.0)) == []
    # no depth in A: nothing to carry
    assert _depth_assoc(la, lb, np.zeros_like(da), db) == []


def test_depth_association_wants_the_share_and_the_points():
    la, da = _wall_view(POSE_A, 1, 2)
    lb, db = _wall_view(POSE_B, 7, 9)
    # B's mask 7 covers only half of what B sees of A's mask 1 (the rest is unlabelled)
    lb_half = lb.copy()
    lb_half[: H // 2][lb_half[: H // 2] == 7] = 0
    lb_half[H // 2 :][lb_half[H // 2 :] == 7] = 8
    got = {(m.label_a, m.label_b) for m in _depth_assoc(la, lb_half, da, db, min_share=0.6)}
    assert (1, 7) not in got and (1, 8) not in got and (2, 9) in got
    assert _depth_assoc(la, lb, da, db, min_points=10**6) == []


def _wall_nodes(ys, objects, x: float = 4.0, z: float = 1.0):
    """A map whose nodes are points on a wall 4 m ahead (world x), one object each."""
    from types import SimpleNamespace

    pts = np.array([[x, y, z] for y in ys], np.float64)
    return SimpleNamespace(node_point=pts, node_instance=np.array(objects, np.int32))


def test_reprojected_nodes_vote_each_mask_to_the_object_whose_points_land_in_it():
    labels, depth = _wall_view(POSE_A, 1, 2, wall_x=4.0)
    # three points of object 40 and one of 41 on the left half, one of 50 on the right
    topo = _wall_nodes([0.5, 0.8, 1.1, 0.9, -0.7], [40, 40, 40, 41, 50])
    got = reprojected_nodes(topo, labels, depth, POSE_A, INTR, HEIGHT)
    assert got == {1: 0, 2: 4}  # mask 1: object 40 (3 votes to 1), its node nearest the robot
    # hidden (something 2 m ahead), behind the camera, or beyond the range: nothing
    assert reprojected_nodes(topo, labels, np.full_like(depth, 2.0), POSE_A, INTR, HEIGHT) == {}
    assert reprojected_nodes(topo, labels, depth, (0.0, 0.0, np.pi), INTR, HEIGHT) == {}
    assert reprojected_nodes(topo, labels, depth, POSE_A, INTR, HEIGHT, max_range=3.5) == {}
    # unlabelled pixels take nothing
    assert reprojected_nodes(topo, np.zeros_like(labels), depth, POSE_A, INTR, HEIGHT) == {}
