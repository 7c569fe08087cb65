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

from evaluation.estimated_map import build_estimated_map, estimated_association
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
    assert out.is_file() and "(estimated)" in r.stdout and "same-object edges" in r.stdout
