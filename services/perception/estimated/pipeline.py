"""Estimated perception of one camera frame against a map, with nothing from the simulator:
segment (the trained network) -> RootSIFT -> localise (VLAD-PR, or GT-PR from a pose the
caller supplies for evaluation) -> associate the frame's masks with the map nodes of the
localised image and its neighbours -> yaw from the essential matrix, else the fallback.

A frame mask matched to a node is matched to every node of that node's object (the map's
zero-weight components) within `window` images of the localised one, as the GT matcher
does with instance ids."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass, field

import numpy as np

from services.perception.config import TRACKS
from services.perception.estimated.association import (
    associate_masks,
    majority_labels,
    reprojected_nodes,
)
from services.perception.estimated.features import (
    Features,
    Verification,
    extract_rootsift,
    matched_points,
    verified_matches,
)
from services.perception.estimated.fixgate import (
    POSITION_AGREE_M,
    POSITION_JUMP_M,
    YAW_AGREE,
    YAW_JUMP,
    FixGate,
)
from services.perception.estimated.mapfeatures import CONTRAST
from services.perception.estimated.odometry import OdometryCalibration
from services.perception.estimated.vlad import PlaceIndex, Vocabulary
from services.perception.estimated.yaw import (
    YawOffsetCalibrator,
    estimate_yaw,
    mask_bearing,
    offset_position,
    predicted_bearing,
    relative_position,
    wrap_angle,
)
from services.perception.localize import nearest_image
from services.perception.matching import GtMatcher
from shared.topomap import TopoMap

# PnP inliers for position="pnp": on validation scene 900's robot frames the offsets with 20-41
# inliers were within 0.06 m of the truth, one with 17 was 0.47 m off
POSITION_MIN_INLIERS = 20

Segment = Callable[[np.ndarray, np.ndarray, float, tuple], np.ndarray]


@dataclass
class FrameEstimate:
    labels: np.ndarray  # (H, W) int32 the frame's masks, 0 = none
    ids: list[int]  # nonzero labels
    matched: list[list[int]]  # per label, its map nodes
    localized: int  # map image, -1 without a map
    pose: tuple[float, float, float]  # localised image position (or PnP's) + estimated yaw
    yaw_from: str  # "essential" | "rotation" | "plane" | "odometry" | "fallback"
    inliers: int  # verified matches with the localised image
    ms: dict[str, float] = field(default_factory=dict)  # per stage
    reprojected: int = 0  # masks matched by projecting map nodes from the tracked pose


class EstimatedPerception:
    """Per-map state: the map images' features and VLAD index, their label images (node + 1),
    and the yaw fallback's calibration."""

    def __init__(
        self,
        topo: TopoMap,
        map_features: Sequence[Features],
        segment: Segment,
        vocabulary: Vocabulary | None,
        window: int = 10,
        associate_window: int = 1,
        min_score: int = 2,
        min_inliers: int = 15,
        mutual: bool = True,
        position: str = "image",
        track: str = "off",
        reproject: bool = False,
        gate: bool = False,
    ) -> None:
        """`position`: "image" = the localised map image's position (the paper's); "pnp" =
        that image's pose moved by the robot's offset from it, PnP of the matches with the
        frame's depth, where accepted (else the image's). `track`: "odometry" = the position is
        carried by the odometry from one PnP fix to the next (a map image's is no fix:
        VLAD-PR's picks lie up to metres from the robot), and where VLAD-PR's pick is verified
        by fewer than `min_inliers` matches the map image nearest that position is the
        localised one; "calibrated" = as "odometry", with the commanded turns corrected by
        what the yaw fixes measured of the base (`OdometryCalibration`). VLAD-PR only: GT-PR
        (a truth pose given) keeps the paper's. `reproject` (with `track`): a frame mask no
        feature matched takes the object whose map node points land in it, projected from
        the tracked pose since the episode's first PnP fix, where the frame's depth there
        agrees (`reprojected_nodes`). `gate` (with `track`): after the episode's first PnP
        fix, a position or yaw fix that jumps from the carried one is taken only once others
        confirm it (`FixGate`)."""
        if position not in ("image", "pnp"):
            raise ValueError(f"position={position!r}: choose image or pnp")
        if track not in TRACKS:
            raise ValueError(f"track={track!r}: choose one of {', '.join(TRACKS)}")
        if len(map_features) != topo.num_images:
            raise ValueError(
                f"{len(map_features)} feature sets for a map of {topo.num_images} images"
            )
        self.topo = topo
        self.features = list(map_features)
        self.segment = segment
        self.associate_window = associate_window
        self.min_score = min_score
        self.min_inliers = min_inliers
        self.mutual = mutual
        self.position = position
        self.track = track
        self.reproject = reproject
        self.gate = gate
        self.position_gate = FixGate(POSITION_JUMP_M, POSITION_AGREE_M)
        self.yaw_gate = FixGate(YAW_JUMP, YAW_AGREE, angular=True)
        self._frame = 0  # frames this episode
        self.index: PlaceIndex | None = None
        if vocabulary is not None:
            self.index = PlaceIndex(vocabulary, topo.intrinsics)
            for f in self.features:
                self.index.add(f)
        # an estimated map's node_instance is its object: matched like GT ids
        self.matcher = GtMatcher(topo, window)
        self._labels: dict[int, np.ndarray] = {}
        self.calibrator = YawOffsetCalibrator()
        self._yaw: float | None = None  # the last yaw, carried by odometry between estimates
        self._xy: tuple[float, float] | None = None  # the last position (tracked)
        self._fixed = False  # a PnP fix this episode: the tracked position is the robot's
        self.odometry = OdometryCalibration()  # track="calibrated"
        self.counts: dict[str, int] = {}
        self.position_counts: dict[str, int] = {}  # position="pnp": accepted, else the image's
        self.place_counts: dict[str, int] = {}  # track="odometry": "place" | "odometry" frames
        self.match_counts: dict[str, int] = {}  # frame masks matched: "features" | "reprojected"

    def reset(self) -> None:
        """A new episode: no yaw or position to carry, a fresh calibration."""
        self._yaw = self._xy = None
        self._fixed = False
        self._frame = 0
        self.position_gate.reset()
        self.yaw_gate.reset()
        self.calibrator = YawOffsetCalibrator()
        self.odometry = OdometryCalibration()

    def map_labels(self, image: int) -> np.ndarray:
        """(H, W) int32 label image of one map image: node id + 1 under each node's mask."""
        if image not in self._labels:
            out = np.zeros(self.topo.image_shape, np.int32)
            for n in self.topo.nodes_of_image(image):
                out[self.topo.mask(int(n))] = int(n) + 1
            self._labels[image] = out
        return self._labels[image]

    def localize(
        self, feats: Features, truth_pose: Sequence[float] | None, intrinsics: tuple
    ) -> tuple[int, dict[int, tuple[np.ndarray, Verification]]]:
        """The map image, and the verified matches with the map images VLAD-PR re-ranked
        (reused by the association when the camera is the map's). With `track`, a pick
        verified by fewer than `min_inliers` matches gives way to the map image nearest the
        position carried by odometry."""
        if truth_pose is not None:  # GT-PR: the nearest map image by position
            return nearest_image(self.topo.image_poses, truth_pose, heading_weight=0.0), {}
        if self.index is None:
            raise ValueError("no place recognition: give a vocabulary or a truth pose (GT-PR)")
        place = self.index.query(feats)
        same_camera = tuple(intrinsics) == tuple(self.index.intrinsics)
        checks = place.checks if same_camera else {}
        if self.track != "off" and self._xy is not None:
            weak = place.inliers.size == 0 or int(place.inliers[0]) < self.min_inliers
            kind = "odometry" if weak else "place"
            self.place_counts[kind] = self.place_counts.get(kind, 0) + 1
            if weak:
                near = nearest_image(self.topo.image_poses, (*self._xy, 0.0), heading_weight=0.0)
                return near, checks
        return place.best, checks

    def __call__(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        camera_height: float,
        intrinsics: tuple[float, float, float, float],
        truth_pose: Sequence[float] | None = None,
        subgoal: int = -1,
        turned: float = 0.0,
        moved: float = 0.0,
    ) -> FrameEstimate:
        """`truth_pose`: GT-PR localisation (evaluation only). `subgoal`: the planner's current
        subgoal node, whose observed bearing calibrates the yaw fallback. `turned`, `moved`:
        radians turned and metres driven since the previous frame (odometry of the commands)."""
        ms: dict[str, float] = {}
        t = time.perf_counter()

        def lap(name: str) -> None:
            nonlocal t
            now = time.perf_counter()
            ms[name] = (now - t) * 1e3
            t = now

        labels = np.asarray(self.segment(rgb, depth, camera_height, intrinsics), np.int32)
        lap("segment")
        feats = extract_rootsift(rgb, contrast_threshold=CONTRAST)
        lap("features")
        tracking = self.track != "off" and truth_pose is None  # GT-PR: the paper's
        gating = self.gate and tracking and self._fixed
        frame, self._frame = self._frame, self._frame + 1
        calibrating = tracking and self.track == "calibrated"
        if calibrating:
            turned = self.odometry.turn(turned, moved)
        # the last yaw turned by what was commanded since: this frame's, unless measured anew
        carried = None if self._yaw is None else wrap_angle(self._yaw + turned)
        if self._xy is not None and self._yaw is not None:  # along the heading half way round
            heading = self._yaw + turned / 2.0
            self._xy = (
                self._xy[0] + moved * math.cos(heading),
                self._xy[1] + moved * math.sin(heading),
            )
        loc, checked = self.localize(feats, truth_pose, intrinsics)
        lap("localize")
        ids = [int(i) for i in np.unique(labels) if i != 0]
        node_of: dict[int, int] = {}  # frame label -> best map node
        best_score: dict[int, int] = {}
        yaw_pts: tuple[np.ndarray, np.ndarray, Verification] | None = None
        lo, hi = (
            max(0, loc - self.associate_window),
            min(self.topo.num_images, loc + 1 + self.associate_window),
        )
        for m in range(lo, hi):
            pairs, ver = checked.get(m) or verified_matches(self.features[m], feats, intrinsics)
            good = pairs[ver.inliers] if len(pairs) else pairs
            if len(good) < self.min_inliers:
                continue
            pm, pf = matched_points(self.features[m], feats, good)
            if m == loc:
                yaw_pts = (*matched_points(self.features[m], feats, pairs), ver)
            for a in associate_masks(
                self.map_labels(m), labels, pm, pf, self.min_score, self.mutual
            ):
                if a.score > best_score.get(a.label_b, 0):
                    node_of[a.label_b], best_score[a.label_b] = a.label_a - 1, a.score
        lap("associate")
        projected, by_features = 0, len(node_of)
        reprojecting = self.reproject and tracking and self._fixed and carried is not None
        if reprojecting and len(node_of) < len(ids):
            pose = (*self._xy, carried)
            found = reprojected_nodes(self.topo, labels, depth, pose, intrinsics, camera_height)
            for label, node in found.items():
                if label not in node_of:
                    node_of[label] = node
                    projected += 1
        lap("reproject")
        for kind, n in (("features", by_features), ("reprojected", projected)):
            self.match_counts[kind] = self.match_counts.get(kind, 0) + n
        objects = [int(self.topo.node_instance[node_of[i]]) for i in ids if i in node_of]
        nodes = iter(self.matcher.match(objects, loc))
        matched = [next(nodes) if i in node_of else [] for i in ids]
        image_yaw = float(self.topo.image_poses[loc, 2])
        x, y = (float(v) for v in self.topo.image_poses[loc, :2])
        fix: tuple[float, float] | None = None  # the robot's offset from the image, by PnP
        est = None
        if yaw_pts is not None:
            pm, pf, ver = yaw_pts
            est = estimate_yaw(pm, pf, intrinsics, self.min_inliers, verification=ver)
            if self.position == "pnp" or tracking:
                off = relative_position(  # every ratio-tested match: PnP's RANSAC verifies
                    pm,
                    pf,
                    depth,
                    intrinsics,
                    self.topo.intrinsics,
                    POSITION_MIN_INLIERS,
                    drop=self.topo.camera_height - camera_height,
                    camera_height=camera_height,
                )
                if off.accepted:
                    fix = offset_position(tuple(self.topo.image_poses[loc]), off)
                    if gating and self._xy is not None:
                        if not self.position_gate.accept(frame, self._xy, fix):
                            fix = None  # held: the carried position stands
                key = "image" if not off.accepted else "pnp" if fix is not None else "held"
                self.position_counts[key] = self.position_counts.get(key, 0) + 1
        if fix is not None:
            x, y = fix
            self._fixed = True
        elif tracking and self._xy is not None:
            x, y = self._xy  # carried since the last fix: a map image is no position fix
        self._xy = (x, y)
        if carried is not None:
            self._yaw = carried
        measured = None if est is None or not est.accepted else wrap_angle(image_yaw + est.yaw)
        if measured is not None and gating and carried is not None:
            if not self.yaw_gate.accept(frame, carried, measured):
                measured = None  # held: the carried yaw stands
        if measured is not None and est is not None:
            yaw, yaw_from = measured, est.method
            if calibrating:
                self.odometry.fix(yaw)
        elif self._yaw is not None:  # the last estimate, turned by what was commanded since
            yaw, yaw_from = self._yaw, "odometry"
        else:  # none yet: the paper's fallback, the image's yaw calibrated by the subgoal
            yaw_from = "fallback"
            self._calibrate(labels, node_of, subgoal, (x, y), image_yaw, intrinsics)
            yaw = self.calibrator.corrected(image_yaw)
        if yaw_from != "fallback":
            self._yaw = yaw
        lap("yaw")
        self.counts[yaw_from] = self.counts.get(yaw_from, 0) + 1
        return FrameEstimate(
            labels,
            ids,
            matched,
            loc,
            (x, y, yaw),
            yaw_from,
            est.inliers if est is not None else 0,
            ms,
            projected,
        )

    def _calibrate(
        self,
        labels: np.ndarray,
        node_of: dict[int, int],
        subgoal: int,
        xy: tuple[float, float],
        yaw: float,
        intrinsics: tuple[float, float, float, float],
    ) -> None:
        """The paper's fallback: the frame mask matched to the planner's subgoal object is
        seen at some bearing; the map predicts another from the uncorrected pose; their
        difference is the yaw error the calibrator tracks."""
        if subgoal < 0 or subgoal >= self.topo.num_nodes:
            return
        obj = self.topo.node_instance[subgoal]
        for label, node in node_of.items():
            if self.topo.node_instance[node] == obj:
                observed = mask_bearing(labels == label, intrinsics)
                if observed is not None:
                    target = self.topo.node_point[subgoal]
                    self.calibrator.update(
                        observed, predicted_bearing(xy, yaw, (target[0], target[1]))
                    )
                return


def match_scores(
    est: FrameEstimate,
    frame_gt: np.ndarray,
    topo: TopoMap,
    map_gt: np.ndarray,
    ignore: Collection[int] = (),
) -> tuple[int, int, int]:
    """(matched, right, wrong) for a frame's masks against ground truth: a matched mask is
    right when its majority GT id (`frame_gt`, (H, W)) is that of its first map node's mask in
    the node's image (`map_gt`, (T, H, W)); masks whose GT id is in `ignore` (structure) are
    counted as matched but not scored."""
    seen = majority_labels(est.labels, frame_gt)
    matched = right = wrong = 0
    for label, nodes in zip(est.ids, est.matched, strict=True):
        if not nodes:
            continue
        matched += 1
        if seen[label] in ignore:
            continue
        node = nodes[0]
        mapped = int(np.bincount(map_gt[topo.node_image[node]][topo.mask(node)]).argmax())
        right, wrong = right + (seen[label] == mapped), wrong + (seen[label] != mapped)
    return matched, right, wrong
