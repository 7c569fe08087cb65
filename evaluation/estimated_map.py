"""The map of a teach run with estimated perception (`intentreact map build --perception
estimated`): the segmenter's masks are the nodes, and
masks of two images are one object when RootSIFT matches, verified by a USAC essential matrix,
land in both (ObjectReact's matcher: a mask pair's score is the number of verified matches
inside both masks). Each image is matched against the next `window`; associated masks become
zero-weight edges. Nothing reads the simulator's instance ids except the association report,
which scores the edges against them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from services.perception.estimated.association import (
    AssociationScores,
    MaskAssociation,
    associate_masks,
    association_scores,
)
from services.perception.estimated.features import (
    Features,
    extract_rootsift,
    matched_points,
    verified_matches,
)
from services.perception.estimated.mapfeatures import image_features, save_map_features
from services.planner.builder import ImageNodes, build_map
from services.sim.traversal import render_traversal
from shared.conventions import MAP_SUFFIX
from shared.mapfile import replacing, save_map
from shared.topomap import TopoMap

WINDOW = 3  # each teach image against the next three
MIN_SCORE = 2  # verified matches inside both masks (chosen on validation scenes)
MIN_INLIERS = 15  # an image pair with fewer verified matches associates nothing


@dataclass
class FeatureAssociation:
    """The builder's Association from verified feature matches between nearby images."""

    labels: np.ndarray  # (T, H, W) int32 estimated masks, 0 = none
    features: list[Features]
    intrinsics: tuple[float, float, float, float]
    window: int = WINDOW
    min_score: int = MIN_SCORE
    min_inliers: int = MIN_INLIERS
    mutual: bool = True  # keep only mask pairs that are each other's best
    # (image a, image b) -> (points in a, points in b) of the verified matches
    matches: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)

    def verified(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
        if (a, b) not in self.matches:
            pairs, check = verified_matches(self.features[a], self.features[b], self.intrinsics)
            good = pairs[check.inliers] if len(pairs) else pairs
            if len(good) < self.min_inliers:
                good = good[:0]
            self.matches[(a, b)] = matched_points(self.features[a], self.features[b], good)
        return self.matches[(a, b)]

    def associate(self, a: int, b: int, pa: np.ndarray, pb: np.ndarray) -> list[MaskAssociation]:
        return associate_masks(self.labels[a], self.labels[b], pa, pb, self.min_score, self.mutual)

    def image_pairs(self, n: int) -> list[tuple[int, int]]:
        return [(a, b) for a in range(n) for b in range(a + 1, min(n, a + 1 + self.window))]

    def __call__(self, images: Sequence[ImageNodes]) -> list[tuple[int, int]]:
        by_image = {im.image: im for im in images}
        out: list[tuple[int, int]] = []
        for a, b in self.image_pairs(len(self.labels)):
            if a not in by_image or b not in by_image:
                continue
            pa, pb = self.verified(a, b)
            if not len(pa):
                continue
            node_a = dict(
                zip(by_image[a].instance_ids.tolist(), by_image[a].node_ids.tolist(), strict=True)
            )
            node_b = dict(
                zip(by_image[b].instance_ids.tolist(), by_image[b].node_ids.tolist(), strict=True)
            )
            for m in self.associate(a, b, pa, pb):
                if m.label_a in node_a and m.label_b in node_b:
                    out.append((node_a[m.label_a], node_b[m.label_b]))
        return out

    def scores(self, gt: np.ndarray, ignore_ids: Sequence[int] = ()) -> AssociationScores:
        """Edge precision / recall of every image pair against GT instance images (T, H, W)."""
        edges = correct = true = 0
        for a, b in self.image_pairs(len(self.labels)):
            pa, pb = self.verified(a, b)
            assoc = self.associate(a, b, pa, pb) if len(pa) else []
            s = association_scores(assoc, self.labels[a], gt[a], self.labels[b], gt[b], ignore_ids)
            edges, correct, true = edges + s.num_edges, correct + s.num_correct, true + s.num_true
        return AssociationScores(edges, correct, true)


def segment_traversal(trav, segmenter) -> np.ndarray:
    """(T, H, W) int32 estimated masks of every teach image."""
    intr = tuple(float(k) for k in np.asarray(trav.intrinsics).ravel())
    return np.stack(
        [
            segmenter(trav.rgb[t], trav.depth[t], trav.camera_height, intr)
            for t in range(len(trav.poses))
        ]
    ).astype(np.int32)


def estimated_association(trav, labels: np.ndarray, **kw) -> FeatureAssociation:
    intr = tuple(float(k) for k in np.asarray(trav.intrinsics).ravel())
    feats = [extract_rootsift(trav.rgb[t]) for t in range(len(trav.poses))]
    return FeatureAssociation(labels, feats, intr, **kw)


def object_ids(topo: TopoMap) -> np.ndarray:
    """(N,) int32 object id of each node, 1..K: the components of the zero-weight edges (one
    physical object as the association found it), numbered in order of first node."""
    zero = topo.edge_weight == 0
    n = topo.num_nodes
    adj = sp.coo_array(
        (np.ones(int(zero.sum())), (topo.edge_src[zero], topo.edge_dst[zero])), shape=(n, n)
    )
    _k, comp = connected_components(adj, directed=False)
    _first, order = np.unique(comp, return_index=True)
    rank = np.empty(order.size, np.int32)
    rank[np.argsort(order)] = np.arange(1, order.size + 1, dtype=np.int32)
    return rank[comp]


def build_estimated_map(
    trav, segmenter, source: str = "", **kw
) -> tuple[TopoMap, FeatureAssociation]:
    """The teach run's map from the segmenter's masks and feature association (no truth ids;
    label 0, the segmenter's background of floor and ceiling, is no node). A node's
    `node_instance` is its estimated object (object_ids), what a goal names."""
    labels = segment_traversal(trav, segmenter)
    assoc = estimated_association(trav, labels, **kw)
    topo = build_map(replace(trav, instances=labels), assoc, structure_ids=(0,), source=source)
    topo.node_instance = object_ids(topo)
    return topo, assoc


def goal_in_estimated_map(topo: TopoMap, gt_instances: np.ndarray, goal: int) -> int:
    """The estimated object a user pointing at true object `goal` in the teach images means:
    the one whose masks cover most of its pixels (then the most of its own pixels). -1 when
    no mask touches it."""
    cover: dict[int, int] = {}
    for node in range(topo.num_nodes):
        hit = int((gt_instances[topo.node_image[node]][topo.mask(node)] == goal).sum())
        if hit:
            obj = int(topo.node_instance[node])
            cover[obj] = cover.get(obj, 0) + hit
    return max(cover, key=lambda o: (cover[o], -o)) if cover else -1


def estimated_map_for(ep, sim, cache_dir: Path, segmenter) -> tuple[Path, int]:
    """The episode's teach-run map built by estimated perception, with its images' features
    beside it, and the estimated object the episode's goal is (what a user would point at in
    the teach images); built on first use, then read from `cache_dir`."""
    path = cache_dir / f"est-v{sim.scene.version}-{ep.scene_seed}-{ep.task}-{ep.index}{MAP_SUFFIX}"
    goal_file = path.with_name(path.name + ".goal")
    if not goal_file.exists():  # written last: its presence means the map is whole
        cache_dir.mkdir(parents=True, exist_ok=True)
        trav = render_traversal(sim, ep.teach_route, look_at=ep.goal_xy, look_object=ep.goal_object)
        topo, _assoc = build_estimated_map(trav, segmenter, source=f"episode {ep.episode_id}")
        save_map_features(image_features(trav.rgb), path)
        with replacing(path) as tmp:
            save_map(topo, tmp)
        goal = goal_in_estimated_map(topo, trav.instances, ep.goal_object)
        with replacing(goal_file) as tmp:
            tmp.write_text(f"{goal}\n")
    return path, int(goal_file.read_text())
