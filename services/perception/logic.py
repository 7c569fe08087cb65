"""GT perception logic: CameraFrame -> PerceptionObjects. Pure (no Zenoh).

Inputs: camera/frame (latest) and goal (fifo; a Goal with `map_path` switches the map).
Without a usable map it still publishes the objects message, with no matches and
localized_image -1, so the planner downstream answers with safe guidance."""

from __future__ import annotations

import logging

import numpy as np

from services.perception.config import PerceptionConfig
from services.perception.localize import most_shared_image, nearest_image
from services.perception.matching import GtMatcher, downsample_nearest
from shared import keys
from shared.conventions import COSTMAP_SHAPE
from shared.mapfile import load_map
from shared.messages import CameraFrame, Goal, Message, PerceptionObjects
from shared.service import Logic, Reject
from shared.topomap import MapError, TopoMap

log = logging.getLogger("intentreact.perception")


class MapLogic(Logic):
    """What both perception modes share: a map loaded at start or switched by a Goal."""

    map_path: str | None = None

    def use_map(self, path: str) -> bool:
        raise NotImplementedError

    def on_goal(self, msg: Goal) -> list[tuple[str, Message]]:
        if msg.map_path and msg.map_path != self.map_path:
            self.use_map(msg.map_path)
        return []


class PerceptionLogic(MapLogic):
    outputs = {keys.OBJECTS: PerceptionObjects}

    def __init__(self, cfg: PerceptionConfig) -> None:
        self.cfg = cfg
        self.inputs = {keys.FRAME: (CameraFrame, "latest"), keys.GOAL: (Goal, "fifo")}
        self.topo: TopoMap | None = None
        self.matcher: GtMatcher | None = None
        self.map_path: str | None = None
        self.last_error = ""
        self._skip = np.array(sorted(set(cfg.structure_ids)), np.int32)
        if cfg.map_path:
            self.use_map(cfg.map_path)

    def use_map(self, path: str) -> bool:
        """Load `path`; on MapError log it, drop the old map (it may be of another scene)."""
        self.map_path = path
        try:
            self.topo = load_map(path)
        except MapError as e:
            self.topo, self.matcher, self.last_error = None, None, str(e)
            log.error("service=perception map_error=%s", e)
            return False
        self.matcher = GtMatcher(self.topo, self.cfg.match_window)
        self.last_error = ""
        log.info(
            "service=perception map=%s nodes=%d images=%d",
            path,
            self.topo.num_nodes,
            self.topo.num_images,
        )
        return True

    def handle(self, key: str, msg: Message, now: float) -> list[tuple[str, Message]]:
        if key == keys.GOAL:
            assert isinstance(msg, Goal)
            return self.on_goal(msg)
        assert isinstance(msg, CameraFrame)
        if msg.instances is None or msg.pose is None:
            raise Reject(
                "no_truth",
                "the frame has no instance ids or no pose: GT perception needs the "
                "simulator's truth (IR_SIM_SEND_TRUTH=true) or IR_PERCEPTION_MODE=estimated",
            )
        return [(keys.OBJECTS, self.objects(msg))]

    def objects(self, frame: CameraFrame) -> PerceptionObjects:
        small = downsample_nearest(frame.instances, COSTMAP_SHAPE)
        ids = np.unique(small)
        ids = [int(i) for i in ids[~np.isin(ids, self._skip)]]
        loc = -1
        matched: list[list[int]] = [[] for _ in ids]
        if self.topo is not None and self.matcher is not None and self.topo.num_images:
            if self.cfg.localize == "shared":
                loc = most_shared_image(self.topo, ids, frame.pose, self.cfg.heading_weight)
            elif self.cfg.localize == "position":
                loc = nearest_image(self.topo.image_poses, frame.pose, heading_weight=0.0)
            else:
                loc = nearest_image(self.topo.image_poses, frame.pose, self.cfg.heading_weight)
            matched = self.matcher.match(ids, loc)
        return PerceptionObjects(
            **frame.header(),
            instances=small.astype(np.int32),
            instance_ids=ids,
            matched_nodes=matched,
            pose=frame.pose,
            localized_image=loc,
            localized_images=[loc] if loc >= 0 else [],
        )

    def stats_extra(self) -> dict:
        return {
            "map": self.map_path or "",
            "nodes": self.topo.num_nodes if self.topo else 0,
            "error": self.last_error,
        }
