"""Estimated perception logic: CameraFrame (RGB + depth, no truth) -> PerceptionObjects.
Pure (no Zenoh); the same messages as GT perception, so nothing downstream changes.

Inputs: camera/frame (latest), goal (fifo; a Goal with `map_path` switches the map),
planner/guidance (latest: its subgoal calibrates the yaw fallback), safety/cmd (latest),
base/odom (fifo: the base's measured motion, preferred to the commands where it comes) and,
for GT-PR only, sim/truth (latest: the true position to localise by). Without a usable map it
publishes the objects with no matches and localized_image -1, as GT perception does."""

from __future__ import annotations

import logging

import numpy as np

from services.perception.config import PerceptionConfig
from services.perception.estimated.mapfeatures import load_map_features
from services.perception.estimated.pipeline import EstimatedPerception
from services.perception.estimated.segmentation import Segmenter
from services.perception.estimated.vlad import load_vocabulary
from services.perception.logic import MapLogic
from services.perception.matching import downsample_nearest
from shared import keys
from shared.conventions import COSTMAP_SHAPE
from shared.mapfile import load_map
from shared.messages import (
    CameraFrame,
    Goal,
    Guidance,
    Message,
    Odometry,
    PerceptionObjects,
    SimTruth,
    VelocityCommand,
)
from shared.odometry import FrameMotion, turned_moved
from shared.service import Reject
from shared.topomap import MapError

log = logging.getLogger("intentreact.perception")


class EstimatedPerceptionLogic(MapLogic):
    outputs = {keys.OBJECTS: PerceptionObjects}

    def __init__(self, cfg: PerceptionConfig) -> None:
        self.cfg = cfg
        self.inputs = {
            keys.FRAME: (CameraFrame, "latest"),
            keys.GOAL: (Goal, "fifo"),
            keys.GUIDANCE: (Guidance, "latest"),
            keys.CMD: (VelocityCommand, "latest"),  # odometry: carries the yaw (and position)
            keys.ODOM: (Odometry, "fifo"),  # the base's own odometry, where it has one
        }
        if cfg.place == "gt":
            self.inputs[keys.SIM_TRUTH] = (SimTruth, "latest")
        # loaded once: a missing file is a configuration error, named at start
        self.segmenter = Segmenter(cfg.segmenter)
        self.vocabulary = load_vocabulary(cfg.vocabulary) if cfg.place == "vlad" else None
        self.pipeline: EstimatedPerception | None = None
        self.map_path: str | None = None
        self.last_error = ""
        self.truth: SimTruth | None = None
        self.subgoal = -1
        self._v, self._w = 0.0, 0.0  # the latest commanded speed (m/s) and turn rate (rad/s)
        self.motion = FrameMotion(cfg.base_odometry)
        self._last: tuple[str, float] | None = None  # (episode, stamp) of the previous frame
        self._started = 0.0  # the episode's first frame stamp
        self._measured = False  # a yaw was accepted this episode
        self.stage_ms: dict[str, float] = {}
        if cfg.map_path:
            self.use_map(cfg.map_path)

    def use_map(self, path: str) -> bool:
        self.map_path = path
        try:
            topo = load_map(path)
            feats = load_map_features(path, topo.num_images)
        except MapError as e:
            self.pipeline, self.last_error = None, str(e)
            log.error("service=perception map_error=%s", e)
            return False
        self.pipeline = EstimatedPerception(
            topo,
            feats,
            self.segmenter,
            self.vocabulary,
            window=self.cfg.match_window,
            associate_window=self.cfg.associate_window,
            min_score=self.cfg.min_score,
            position=self.cfg.position,
            track=self.cfg.track,
            reproject=self.cfg.reproject,
            gate=self.cfg.gate,
        )
        self.last_error = ""
        log.info(
            "service=perception mode=estimated place=%s map=%s nodes=%d images=%d",
            self.cfg.place,
            path,
            topo.num_nodes,
            topo.num_images,
        )
        return True

    def handle(self, key: str, msg: Message, now: float) -> list[tuple[str, Message]]:
        if key == keys.GOAL:
            assert isinstance(msg, Goal)
            return self.on_goal(msg)
        if key == keys.GUIDANCE:
            assert isinstance(msg, Guidance)
            self.subgoal = msg.subgoal_node
            return []
        if key == keys.SIM_TRUTH:
            assert isinstance(msg, SimTruth)
            self.truth = msg
            return []
        if key == keys.CMD:
            assert isinstance(msg, VelocityCommand)
            self._v, self._w = float(msg.v), float(msg.w)
            return []
        if key == keys.ODOM:
            assert isinstance(msg, Odometry)
            self.motion.odometry(msg)
            return []
        assert isinstance(msg, CameraFrame)
        if msg.rgb is None:
            raise Reject("no_rgb", "estimated perception needs colour frames (IR_SIM_SEND_RGB)")
        return [(keys.OBJECTS, self.objects(msg))]

    def objects(self, frame: CameraFrame) -> PerceptionObjects:
        if self.pipeline is None:
            labels = self.segmenter(frame.rgb, frame.depth, frame.camera_height, frame.intrinsics)
            return _message(frame, labels, {})
        truth_pose = None
        if self.cfg.place == "gt":
            if self.truth is None:
                raise Reject("no_truth", "GT-PR localises by sim/truth; none has arrived yet")
            truth_pose = self.truth.pose
        turned = moved = 0.0
        measured = self.motion.between(frame.stamp, frame.episode_id)
        if self._last is None or self._last[0] != frame.episode_id or frame.stamp < self._last[1]:
            self.pipeline.reset()  # a new episode (or time went back): nothing to carry
            self._started, self._measured = frame.stamp, False
        elif measured is not None:  # the base's own measure since the last frame
            turned, moved = turned_moved(measured)
        else:  # what was commanded since
            dt = min(frame.stamp - self._last[1], 1.0)
            turned, moved = self._w * dt, self._v * dt
        self._last = (frame.episode_id, frame.stamp)
        est = self.pipeline(
            frame.rgb,
            frame.depth,
            frame.camera_height,
            frame.intrinsics,
            truth_pose=truth_pose,
            subgoal=self.subgoal,
            turned=turned,
            moved=moved,
        )
        self.stage_ms = est.ms
        self._measured |= est.yaw_from != "fallback"
        searching = frame.stamp - self._started < self.cfg.heading_search_s
        return _message(
            frame,
            est.labels,
            dict(zip(est.ids, est.matched, strict=True)),
            pose=est.pose,
            localized_image=est.localized,
            localized_images=[est.localized] if est.localized >= 0 else [],
            heading_known=self._measured or not searching,
        )

    def _held_stats(self) -> dict:
        """Per kind of fix (position, yaw): fixes that jumped and were held, and jumps taken
        once others confirmed them (`FixGate`)."""
        if self.pipeline is None or not self.pipeline.gate:
            return {}
        gates = {"position": self.pipeline.position_gate, "yaw": self.pipeline.yaw_gate}
        return {k: {"held": g.held, "confirmed": g.confirmed} for k, g in gates.items()}

    def stats_extra(self) -> dict:
        return {
            "mode": "estimated",
            "place": self.cfg.place,
            "map": self.map_path or "",
            "nodes": self.pipeline.topo.num_nodes if self.pipeline else 0,
            "error": self.last_error,
            "yaw_from": dict(self.pipeline.counts) if self.pipeline else {},
            "position_from": dict(self.pipeline.position_counts) if self.pipeline else {},
            "place_from": dict(self.pipeline.place_counts) if self.pipeline else {},
            "matched_by": dict(self.pipeline.match_counts) if self.pipeline else {},
            "fixes_held": self._held_stats(),
            "stage_ms": {k: round(v, 1) for k, v in self.stage_ms.items()},
            "odometry": self._odometry_stats(),
            "motion_from": dict(self.motion.counts),
        }

    def _odometry_stats(self) -> dict:
        """track="calibrated": what the yaw fixes measured of the base this episode."""
        if self.pipeline is None or self.cfg.track != "calibrated":
            return {}
        cal = self.pipeline.odometry
        return {
            "turn_gain": round(cal.gain, 4),
            "curvature_rad_per_m": round(cal.curvature, 4),
            "stretches": cal.stretches,
            "rejected": cal.rejected,
        }


def _message(
    frame: CameraFrame, labels: np.ndarray, matched: dict[int, list[int]], **where
) -> PerceptionObjects:
    """The objects message: the masks at costmap size, each with its map nodes. A small mask
    can vanish at that size; only the ids still there are listed."""
    small = downsample_nearest(np.asarray(labels, np.int32), COSTMAP_SHAPE)
    ids = [int(i) for i in np.unique(small) if i != 0]
    return PerceptionObjects(
        **frame.header(),
        instances=small,
        instance_ids=ids,
        matched_nodes=[matched.get(i, []) for i in ids],
        **where,
    )
