"""The estimated map of a rendered teach run: RootSIFT association of masks across nearby
images is precise against the simulator's ids (on its own masks, so association alone is
judged), the builder turns the associations into zero-weight edges, and `map build
--perception estimated` runs the shipped segmenter on a saved traversal."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from evaluation.estimated_map import build_estimated_map, estimated_association, object_purity
from services.planner.builder import build_map
from services.sim.traversal import imitate_teach_runs
from shared.launcher import REPO
from shared.traversal import save_traversal

SEED = 900  # a validation scene (version 2, textured)
FRAMES = 12


@pytest.fixture(scope="module")
def teach():
    scene, (trav,) = imitate_teach_runs(SEED, 2)
    n = min(FRAMES, len(trav.poses))
    short = replace(
        trav,
        rgb=trav.rgb[:n],
        depth=trav.depth[:n],
        instances=trav.instances[:n],
        poses=trav.poses[:n],
    )
    return short, scene


def _gt_masks(trav, scene) -> np.ndarray:
    return np.where(np.isin(trav.instances, list(scene.structure_ids)), 0, trav.instances)


def test_association_on_true_masks_is_precise(teach):
    trav, scene = teach
    assoc = estimated_association(trav, _gt_masks(trav, scene).astype(np.int32))
    s = assoc.scores(trav.instances, scene.structure_ids)
    assert s.num_edges >= 20, s
    assert s.precision >= 0.9, s  # measured 0.98-1.0 on validation scenes 900-902
    assert 0.02 < s.recall <= 1.0, s  # true pairs include masks with too few keypoints


def test_depth_association_on_true_masks_is_precise_and_finds_most_pairs(teach):
    trav, scene = teach
    labels = _gt_masks(trav, scene).astype(np.int32)
    depth = estimated_association(trav, labels, "depth").scores(trav.instances, scene.structure_ids)
    feats = estimated_association(trav, labels).scores(trav.instances, scene.structure_ids)
    # measured on these 12 frames: 550 of 550 edges correct, recall 0.64 (features 83, 0.10)
    assert depth.precision >= 0.98, depth
    assert depth.recall >= 0.5 and depth.num_correct >= 4 * feats.num_correct, (depth, feats)


def test_depth_association_drops_pairs_whose_masks_lie_apart(teach):
    trav, scene = teach
    labels = _gt_masks(trav, scene).astype(np.int32)

    def scored(gap):
        assoc = estimated_association(trav, labels, "depth", max_gap=gap)
        return assoc.scores(trav.instances, scene.structure_ids)

    loose, tight = scored(None), scored(0.5)
    assert tight.num_edges < loose.num_edges and tight.precision >= loose.precision
    assert scored(0.0).num_edges == 0  # no two views place a mask at the very same point


def test_depth_association_reads_the_teach_poses(teach):
    """Poses 10 deg off, alternately left and right, carry masks onto the wrong surfaces."""
    trav, scene = teach
    labels = _gt_masks(trav, scene).astype(np.int32)
    turn = np.radians(10.0) * np.where(np.arange(len(trav.poses)) % 2, 1.0, -1.0)
    bad = replace(trav, poses=trav.poses + np.stack([0 * turn, 0 * turn, turn], axis=1))
    s = estimated_association(bad, labels, "depth").scores(trav.instances, scene.structure_ids)
    assert s.recall < 0.2 and s.precision < 0.9, s  # measured 0.04 and 0.77


def test_object_purity_counts_nodes_whose_object_mixes_true_objects(teach):
    trav, scene = teach
    labels = _gt_masks(trav, scene).astype(np.int32)
    topo = build_map(replace(trav, instances=labels), structure_ids=(0,))  # true ids joined
    assert object_purity(topo, trav.instances) == 1.0
    true = topo.node_instance.copy()
    topo.node_instance = np.ones_like(true)  # one object for the whole map
    _ids, counts = np.unique(true, return_counts=True)
    assert object_purity(topo, trav.instances) == counts.max() / true.size < 0.2


def test_the_truth_bound_associates_every_pair_and_nothing_else(teach):
    trav, scene = teach
    labels = _gt_masks(trav, scene).astype(np.int32)
    bound = estimated_association(trav, labels, "truth", structure_ids=scene.structure_ids)
    s = bound.scores(trav.instances, scene.structure_ids)
    assert s.num_edges > 0 and s.precision == 1.0 and s.recall == 1.0, s


def test_an_unknown_association_is_named():
    with pytest.raises(ValueError, match="association='sift'"):
        estimated_association(None, np.zeros((1, 2, 2), np.int32), "sift")


def test_the_builder_joins_associated_masks_with_zero_weight_edges(teach):
    trav, scene = teach
    labels = _gt_masks(trav, scene).astype(np.int32)
    topo, assoc = build_estimated_map(trav, lambda rgb, depth, h, intr, _l=iter(labels): next(_l))
    zero = topo.edge_weight == 0
    assert zero.sum() > 0 and topo.num_images == len(trav.poses)
    # every zero-weight edge joins masks of the same true object (the masks here are true)
    inst = topo.node_instance
    same = inst[topo.edge_src[zero]] == inst[topo.edge_dst[zero]]
    assert same.mean() >= 0.9, same.mean()
    assert assoc.matches, "no image pair was matched"


def test_map_build_estimated_runs_the_shipped_segmenter(teach, tmp_path):
    model = REPO / "weights" / "seg" / "segmenter.onnx"
    assert model.is_file(), "weights/seg/segmenter.onnx is shipped (intentreact train seg)"
    trav, _ = teach
    path = save_traversal(tmp_path / "teach.npz", trav)
    out = tmp_path / "est.irmap"
    r = subprocess.run(
        [sys.executable, "-c", "from intentreact.cli import main; main()", "map", "build",
         str(path), "-o", str(out), "--perception", "estimated", "--model", str(model)],
        capture_output=True, text=True, timeout=300, cwd=REPO,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert out.is_file() and "(estimated, features)" in r.stdout and "same-object edges" in r.stdout


def test_map_build_estimated_with_depth_association_and_a_bad_choice(teach, tmp_path):
    trav, scene = teach
    path = save_traversal(tmp_path / "teach.npz", trav)
    cmd = [sys.executable, "-c", "from intentreact.cli import main; main()", "map", "build",
           str(path), "-o", str(tmp_path / "est.irmap"), "--perception", "estimated"]  # fmt: skip
    r = subprocess.run(
        [*cmd, "--association", "depth"], capture_output=True, text=True, timeout=300, cwd=REPO
    )
    assert r.returncode == 0, r.stderr
    assert "(estimated, depth)" in r.stdout
    zero = int(r.stdout.split(" intra-image + ")[1].split()[0])
    r = subprocess.run(
        [*cmd, "--association", "sift"], capture_output=True, text=True, timeout=300, cwd=REPO
    )
    assert r.returncode == 2 and "--association 'sift'" in r.stderr
    assert zero > 0
