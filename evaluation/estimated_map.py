"""The map of a teach run with estimated perception (`intentreact map build --perception
estimated`): the segmenter's masks are the nodes, and masks of two images are one object
when the association says so. Each image is associated with the next `window`; associated
masks become zero-weight edges. Two associations:

- `features`: RootSIFT matches, verified by a USAC essential matrix, landing in both masks
  (ObjectReact's matcher: a mask pair's score is the number of verified matches inside both).
- `depth`: each mask's pixels carried into the other image by the teach run's depth and
  poses (`associate_by_depth`), so a mask with few keypoints on it is associated too.

Nothing reads the simulator's instance ids except the association report, which scores the
edges against them."""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from services.perception.estimated.association import (
    AssociationScores,
    MaskAssociation,
    View,
    associate_by_depth,
    associate_masks,
    association_scores,
    majority_labels,
)
from services.perception.estimated.features import (
    Features,
    extract_rootsift,
    matched_points,
    verified_matches,
)
from services.perception.estimated.mapfeatures import image_features, save_map_features
from services.perception.estimated.segmentation_metrics import joint_histogram
from services.planner.builder import ImageNodes, back_project, build_map
from services.sim.traversal import render_traversal
from shared.conventions import MAP_SUFFIX
from shared.mapfile import replacing, save_map
from shared.topomap import TopoMap

WINDOW = 3  # each teach image against the next three
MIN_SCORE = 2  # verified matches inside both masks (chosen on validation scenes)
MIN_INLIERS = 15  # an image pair with fewer verified matches associates nothing
BACK_VIEWS_WINDOW = 2 * WINDOW  # with a back view after each frame: the same frames each way
ASSOCIATIONS = ("features", "depth")  # what a robot can run; "truth" bounds them in evaluation
# depth association (chosen on validation scenes): points per mask pair, share of a mask's
# points the other image sees that must land in its partner, pixel stride, and how far apart
# (metres) the two masks' 3D points may be (as the map's nodes place them)
MIN_POINTS = 3
MIN_SHARE = 0.5
STEP = 2
MAX_GAP = 0.5


class PairAssociation:
    """The builder's Association from mask pairs of nearby images (`pair`), and its edge
    precision / recall against GT instance images."""

    labels: np.ndarray  # (T, H, W) int32 estimated masks, 0 = none
    window: int

    def pair(self, a: int, b: int) -> list[MaskAssociation]:
        raise NotImplementedError

    def image_pairs(self, n: int) -> list[tuple[int, int]]:
        return [(a, b) for a in range(n) for b in range(a + 1, min(n, a + 1 + self.window))]

    def __call__(self, images: Sequence[ImageNodes]) -> list[tuple[int, int]]:
        by_image = {im.image: im for im in images}
        out: list[tuple[int, int]] = []
        for a, b in self.image_pairs(len(self.labels)):
            if a not in by_image or b not in by_image:
                continue
            found = self.pair(a, b)
            if not found:
                continue
            node_a = dict(
                zip(by_image[a].instance_ids.tolist(), by_image[a].node_ids.tolist(), strict=True)
            )
            node_b = dict(
                zip(by_image[b].instance_ids.tolist(), by_image[b].node_ids.tolist(), strict=True)
            )
            for m in found:
                if m.label_a in node_a and m.label_b in node_b:
                    out.append((node_a[m.label_a], node_b[m.label_b]))
        return out

    def scores(self, gt: np.ndarray, ignore_ids: Sequence[int] = ()) -> AssociationScores:
        """Edge precision / recall of every image pair against GT instance images (T, H, W)."""
        edges = correct = true = 0
        for a, b in self.image_pairs(len(self.labels)):
            assoc = self.pair(a, b)
            s = association_scores(assoc, self.labels[a], gt[a], self.labels[b], gt[b], ignore_ids)
            edges, correct, true = edges + s.num_edges, correct + s.num_correct, true + s.num_true
        return AssociationScores(edges, correct, true)


@dataclass
class DepthAssociation(PairAssociation):
    """Masks of nearby teach images associated by reprojection through the teach run's depth
    and poses (the robot's odometry on a real teach run)."""

    labels: np.ndarray  # (T, H, W) int32 estimated masks, 0 = none
    depth: np.ndarray  # (T, H, W) float32 z-depth, metres
    poses: np.ndarray  # (T, 3) camera pose (x, y, yaw) of each image
    intrinsics: tuple[float, float, float, float]
    camera_height: float
    window: int = WINDOW
    min_points: int = MIN_POINTS
    min_share: float = MIN_SHARE
    step: int = STEP
    max_gap: float | None = MAX_GAP  # None: no check
    _points: dict[int, dict[int, np.ndarray]] = field(default_factory=dict, repr=False)

    def points(self, t: int) -> dict[int, np.ndarray]:
        """World point of each mask of image t, as the builder places its node: the mask's
        pixel centroid at the median of its usable depth."""
        if t not in self._points:
            labels, depth = self.labels[t], self.depth[t]
            out: dict[int, np.ndarray] = {}
            for label in np.unique(labels[labels != 0]).tolist():
                m = labels == label
                d = depth[m]
                d = d[np.isfinite(d) & (d > 0)]
                if d.size:
                    v, u = np.nonzero(m)
                    out[label] = back_project(
                        float(u.mean()),
                        float(v.mean()),
                        float(np.median(d)),
                        self.poses[t],
                        self.intrinsics,
                        self.camera_height,
                    )
            self._points[t] = out
        return self._points[t]

    def near(self, a: int, b: int, m: MaskAssociation) -> bool:
        if self.max_gap is None:
            return True
        pa, pb = self.points(a).get(m.label_a), self.points(b).get(m.label_b)
        return pa is not None and pb is not None and np.linalg.norm(pa - pb) <= self.max_gap

    def pair(self, a: int, b: int) -> list[MaskAssociation]:
        found = associate_by_depth(
            View(self.labels[a], self.depth[a], self.poses[a]),
            View(self.labels[b], self.depth[b], self.poses[b]),
            self.intrinsics,
            self.camera_height,
            self.min_points,
            self.min_share,
            self.step,
        )
        return [m for m in found if self.near(a, b, m)]


@dataclass
class FeatureAssociation(PairAssociation):
    """Masks of nearby images associated by verified feature matches."""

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

    def pair(self, a: int, b: int) -> list[MaskAssociation]:
        pa, pb = self.verified(a, b)
        return self.associate(a, b, pa, pb) if len(pa) else []


@dataclass
class TruthAssociation(PairAssociation):
    """An evaluation bound, not a perception: masks of nearby images are one object when
    their majority true instance ids agree (each mask of A with the mask of B holding most
    pixels of that id). The masks stay the segmenter's; only the association is perfect."""

    labels: np.ndarray  # (T, H, W) int32 estimated masks, 0 = none
    instances: np.ndarray  # (T, H, W) true instance ids of the teach images
    structure_ids: tuple[int, ...] = ()
    window: int = WINDOW

    def pair(self, a: int, b: int) -> list[MaskAssociation]:
        skip = set(self.structure_ids) | {0}
        ga = majority_labels(self.labels[a], self.instances[a])
        le, lg, counts = joint_histogram(self.labels[b], self.instances[b])
        best_b: dict[int, tuple[int, int]] = {}  # true id -> (pixels, -label) of B's best mask
        for i, e in enumerate(le.tolist()):
            if e == 0:
                continue
            j = int(counts[i].argmax())
            g = int(lg[j])
            best_b[g] = max(best_b.get(g, (-1, 0)), (int(counts[i, j]), -e))
        return [
            MaskAssociation(label_a, -best_b[g][1], best_b[g][0])
            for label_a, g in sorted(ga.items())
            if g not in skip and g in best_b
        ]


def segment_traversal(trav, segmenter) -> np.ndarray:
    """(T, H, W) int32 estimated masks of every teach image."""
    intr = tuple(float(k) for k in np.asarray(trav.intrinsics).ravel())
    return np.stack(
        [
            segmenter(trav.rgb[t], trav.depth[t], trav.camera_height, intr)
            for t in range(len(trav.poses))
        ]
    ).astype(np.int32)


def estimated_association(
    trav, labels: np.ndarray, association: str = "features", **kw
) -> PairAssociation:
    """The teach run's mask association: `features` (RootSIFT) or `depth` (reprojection);
    `truth` (the traversal's instance ids) only as an evaluation bound."""
    if association == "truth":
        return TruthAssociation(labels, np.asarray(trav.instances), **kw)
    if association not in ASSOCIATIONS:
        raise ValueError(f"association={association!r}: choose " + " or ".join(ASSOCIATIONS))
    intr = tuple(float(k) for k in np.asarray(trav.intrinsics).ravel())
    if association == "depth":
        depth = np.asarray(trav.depth)
        poses = np.asarray(trav.poses, np.float64)
        return DepthAssociation(labels, depth, poses, intr, float(trav.camera_height), **kw)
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


def back_view_options() -> dict:
    """`build_estimated_map` options for a teach run with a back view after every frame: the
    association window spans as many frames facing each way, and the two views of one place
    are linked."""
    return {"window": BACK_VIEWS_WINDOW, "link_same_place": True}


def build_estimated_map(
    trav,
    segmenter,
    source: str = "",
    association: str = "features",
    link_same_place: bool = False,
    **kw,
) -> tuple[TopoMap, PairAssociation]:
    """The teach run's map from the segmenter's masks and their association (no truth ids;
    label 0, the segmenter's background of floor and ceiling, is no node). A node's
    `node_instance` is its estimated object (object_ids), what a goal names.
    `link_same_place`: views taken at one place are linked (`same_place_edges`)."""
    labels = segment_traversal(trav, segmenter)
    assoc = estimated_association(trav, labels, association, **kw)
    topo = build_map(
        replace(trav, instances=labels),
        assoc,
        structure_ids=(0,),
        source=source,
        link_same_place=link_same_place,
    )
    topo.node_instance = object_ids(topo)
    return topo, assoc


def object_purity(topo: TopoMap, gt_instances: np.ndarray) -> float:
    """Share of the map's nodes whose true object (the majority GT id of the mask) is their
    estimated object's most common one: 1.0 when no estimated object mixes true objects. A
    wrong same-object edge joins two objects' components, which lowers it more than edge
    precision shows."""
    if topo.num_nodes == 0:
        return float("nan")
    true = np.empty(topo.num_nodes, np.int64)
    for node in range(topo.num_nodes):
        ids, counts = np.unique(
            gt_instances[topo.node_image[node]][topo.mask(node)], return_counts=True
        )
        true[node] = ids[counts.argmax()]
    agree = 0
    for obj in np.unique(topo.node_instance):
        _ids, counts = np.unique(true[topo.node_instance == obj], return_counts=True)
        agree += int(counts.max())
    return agree / topo.num_nodes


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


@functools.cache
def shipped_segmenter():
    """The perception service's default segmenter, loaded once per process (benchmark and
    rollout workers build their episodes' maps with it)."""
    from services.perception.config import PerceptionConfig
    from services.perception.estimated.segmentation import Segmenter

    return Segmenter(PerceptionConfig().segmenter)


def estimated_map_for(
    ep, sim, cache_dir: Path, segmenter, association: str = "features", back_views: bool = False
) -> tuple[Path, int]:
    """The episode's teach-run map built by estimated perception, with its images' features
    beside it, and the estimated object the episode's goal is (what a user would point at in
    the teach images); built on first use, then read from `cache_dir`. `back_views`: the teach
    run also looks back from every frame (a rear camera), and each image is associated with
    the next `BACK_VIEWS_WINDOW` (the same number of frames facing its way)."""
    kind = "" if association == "features" else f"{association}-"  # features: the first maps
    # "back3": back views linked to the view ahead at the same place (the first lacked it),
    # bridged among the views facing the same way (the second bridged them in order)
    kind += "back3-" if back_views else ""
    name = f"est-{kind}v{sim.scene.version}-{ep.scene_seed}-{ep.task}-{ep.index}{MAP_SUFFIX}"
    path = cache_dir / name
    goal_file = path.with_name(path.name + ".goal")
    if not goal_file.exists():  # written last: its presence means the map is whole
        cache_dir.mkdir(parents=True, exist_ok=True)
        trav = render_traversal(
            sim,
            ep.teach_route,
            look_at=ep.goal_xy,
            look_object=ep.goal_object,
            back_views=back_views,
        )
        kw = back_view_options() if back_views else {}
        if association == "truth":
            kw["structure_ids"] = tuple(sim.scene.structure_ids)
        topo, _assoc = build_estimated_map(
            trav, segmenter, source=f"episode {ep.episode_id}", association=association, **kw
        )
        save_map_features(image_features(trav.rgb), path)
        with replacing(path) as tmp:
            save_map(topo, tmp)
        goal = goal_in_estimated_map(topo, trav.instances, ep.goal_object)
        with replacing(goal_file) as tmp:
            tmp.write_text(f"{goal}\n")
    return path, int(goal_file.read_text())
