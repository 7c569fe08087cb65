"""Visualisation logic (no Zenoh, no server): the stack's messages in, Foxglove messages
out as `Record`s handed to a `Sink` (the WebSocket server and MCAP writer in the service,
a list in tests).

Nothing goes back on the bus (`outputs` is empty). Inputs are all `latest` except the goal:
a slow viewer shows the newest frame, never a backlog. Each input kind is shown once per
camera frame (new `seq`) and at most `max_hz` on average; a repeated seq (the safety watchdog's stops
reuse the last frame's seq) at most `repeat_hz`. Topics nobody subscribes to (and no MCAP
file records) are not even drawn, so an idle viewer costs little more than decoding.
"""

from __future__ import annotations

import logging
import math
from collections import Counter, deque
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from foxglove import messages as fm

from services.viz import draw, scene
from services.viz.config import VizConfig
from services.viz.topograph import MapGraph
from shared import keys
from shared.messages import (
    CameraFrame,
    Goal,
    Guidance,
    Message,
    SimTruth,
    VelocityCommand,
    Waypoints,
)
from shared.service import Logic, Reject
from shared.topomap import MapError

log = logging.getLogger("intentreact.viz")

TF = "/tf"
CAMERA = "/camera/image"
CALIBRATION = "/camera/calibration"
COSTMAP = "/costmap/image"
BEV_IMAGE = "/bev/image"
BEV_GRID = "/bev/grid"
WAYPOINTS = "/robot/waypoints"
INTENT = "/robot/intent"
POSE = "/robot/pose"
TRAJECTORY = "/robot/trajectory"
GRAPH = "/map/graph"
PATH = "/map/path"
STATUS = "/status"

# The one-line state of the loop for Plot / Raw Messages panels (JSON channel).
STATUS_SCHEMA: dict[str, Any] = {
    "title": "intentreact.VizStatus",
    "type": "object",
    "properties": {
        "seq": {"type": "integer"},
        "stamp": {"type": "number"},
        "age_ms": {
            "type": ["number", "null"],
            "description": "capture to command arriving here; null under simulated time",
        },
        "v": {"type": "number"},
        "w": {"type": "number"},
        "stopped": {"type": "boolean"},
        "refined": {"type": "boolean"},
        "reason": {"type": "string"},
        "intent_deg": {"type": "number"},
        "intent_source": {"type": "string"},
        "fallback": {"type": "boolean"},
        "method": {"type": "string"},
        "subgoal_from": {"type": "string"},
        "subgoal_node": {"type": "integer"},
        "remaining": {"type": "number"},
        "goal_object": {"type": "integer"},
        "path_nodes": {"type": "integer"},
    },
}

# Topic -> Foxglove message class (dict: a JSON channel with that schema). The sink makes
# one channel each; every topic is listed in docs/viz.md and docs/foxglove_layout.json.
TOPICS: dict[str, Any] = {
    TF: fm.FrameTransforms,
    CAMERA: fm.CompressedImage,
    CALIBRATION: fm.CameraCalibration,
    COSTMAP: fm.CompressedImage,
    BEV_IMAGE: fm.CompressedImage,
    BEV_GRID: fm.Grid,
    WAYPOINTS: fm.SceneUpdate,
    INTENT: fm.SceneUpdate,
    POSE: fm.PoseInFrame,
    TRAJECTORY: fm.SceneUpdate,
    GRAPH: fm.SceneUpdate,
    PATH: fm.SceneUpdate,
    STATUS: STATUS_SCHEMA,
}


@dataclass(frozen=True)
class Record:
    topic: str
    message: Any  # a foxglove.messages object, or a dict on a JSON topic
    log_time_ns: int


class Sink(Protocol):
    def wants(self, topic: str) -> bool:
        """Whether anything takes `topic` now (else it is not drawn at all)."""
        ...

    def log(self, records: list[Record]) -> None: ...

    def fresh(self) -> set[str]:
        """Topics subscribed to since the last call (their rarely sent state is re-sent)."""
        ...

    def stats(self) -> dict: ...


class NullSink:
    """Takes nothing: the logic as `build()` makes it, before the service attaches its sink."""

    def wants(self, topic: str) -> bool:
        return False

    def log(self, records: list[Record]) -> None:
        pass

    def fresh(self) -> set[str]:
        return set()

    def stats(self) -> dict:
        return {}


class ListSink:
    """Keeps every record; wants every topic (tests)."""

    def __init__(self) -> None:
        self.records: list[Record] = []

    def wants(self, topic: str) -> bool:
        return True

    def log(self, records: list[Record]) -> None:
        self.records.extend(records)

    def fresh(self) -> set[str]:
        return set()

    def stats(self) -> dict:
        return {}

    def topics(self) -> set[str]:
        return {r.topic for r in self.records}

    def last(self, topic: str) -> Any:
        return next(r.message for r in reversed(self.records) if r.topic == topic)


class Throttle:
    """Per input kind: new seqs at most `max_hz` on average (a token bucket of two, so the
    jitter of a camera running at exactly `max_hz` drops nothing), the same seq again at
    most every 1/repeat_hz s."""

    BURST = 2.0

    def __init__(self, max_hz: float, repeat_hz: float) -> None:
        self.rate, self.min_repeat = max_hz, 1.0 / repeat_hz
        self.last: dict[str, tuple[int, float]] = {}  # kind -> (seq, time) last passed
        self.bucket: dict[str, tuple[float, float]] = {}  # kind -> (tokens, time)
        self.skipped: Counter[str] = Counter()

    def allow(self, kind: str, seq: int, now: float) -> bool:
        prev = self.last.get(kind)
        if prev is not None and seq == prev[0]:
            # A clock step backwards (lock-step resets) must not freeze the view.
            if 0.0 <= now - prev[1] < self.min_repeat:
                self.skipped[kind] += 1
                return False
        else:
            tokens, t = self.bucket.get(kind, (self.BURST, now))
            tokens = min(self.BURST, tokens + max(0.0, now - t) * self.rate)
            if tokens < 1.0:
                self.bucket[kind] = (tokens, now)
                self.skipped[kind] += 1
                return False
            self.bucket[kind] = (tokens - 1.0, now)
        self.last[kind] = (seq, now)
        return True


class VizLogic(Logic):
    outputs: dict = {}

    def __init__(self, cfg: VizConfig | None = None, sink: Sink | None = None) -> None:
        self.cfg = cfg = cfg or VizConfig()
        self.sink: Sink = sink if sink is not None else NullSink()
        self.inputs = {
            keys.FRAME: (CameraFrame, "latest"),
            keys.GUIDANCE: (Guidance, "latest"),
            keys.WAYPOINTS: (Waypoints, "latest"),
            keys.CMD: (VelocityCommand, "latest"),
            keys.SIM_TRUTH: (SimTruth, "latest"),
            keys.GOAL: (Goal, "fifo"),
        }
        self.tick_hz = 2.0  # re-sends the graph to new viewers and every graph_period_s
        self.throttle = Throttle(cfg.max_hz, cfg.repeat_hz)
        self.geometry = draw.BevGeometry(cfg.bev_forward, cfg.bev_behind, cfg.bev_lateral)
        self.published: Counter[str] = Counter()
        self.graph: MapGraph | None = None
        self.map_error = ""
        self.goal_object = -1
        self.subgoal = -1
        self.path: list[int] = []
        self._path_key: tuple | None = None
        self._graph_sent = -math.inf
        self._traj: dict[str, deque[tuple[float, float]]] = {
            "odometry": deque(maxlen=cfg.trajectory_points),
            "truth": deque(maxlen=cfg.trajectory_points),
        }
        self._episode = {"odometry": "", "truth": ""}
        self._traj_sent = -math.inf
        self._waypoints: Waypoints | None = None
        self._guidance: Guidance | None = None
        if cfg.map_path:
            self._load_map(cfg.map_path)

    # -- runtime hooks ----------------------------------------------------------------------
    def handle(self, key: str, msg: Message, now: float) -> list:
        self.emit(self.convert(key, msg, now))
        return []

    def tick(self, now: float) -> list:
        # The graph is sent when it changes; a viewer that subscribes later gets it here.
        new_viewer = bool(self.sink.fresh() & {GRAPH, PATH})
        if self.graph is not None and (
            new_viewer or now - self._graph_sent >= self.cfg.graph_period_s
        ):
            self.emit(self._graph_records(now, now))
        return []

    def stats_extra(self) -> dict:
        return {
            "published": dict(self.published),
            "throttled": dict(self.throttle.skipped),
            "map": self.graph.path if self.graph else "",
            "map_error": self.map_error,
            "goal": self.goal_object,
            **self.sink.stats(),
        }

    def emit(self, records: list[Record]) -> None:
        if records:
            self.sink.log(records)
            self.published.update(r.topic for r in records)

    # -- conversion (pure: messages in, records out) ----------------------------------------
    def convert(self, key: str, msg: Message, now: float) -> list[Record]:
        if key == keys.GOAL:
            assert isinstance(msg, Goal)
            return self._on_goal(msg, now)
        if key == keys.SIM_TRUTH:
            assert isinstance(msg, SimTruth)
            self._track("truth", msg.episode_id, msg.pose)
            return self._trajectory(msg.stamp, now)
        if not self.throttle.allow(key, msg.seq, now):
            return []
        if key == keys.FRAME:
            assert isinstance(msg, CameraFrame)
            return self._on_frame(msg, now)
        if key == keys.GUIDANCE:
            assert isinstance(msg, Guidance)
            return self._on_guidance(msg, now)
        if key == keys.WAYPOINTS:
            assert isinstance(msg, Waypoints)
            return self._on_waypoints(msg, now)
        if key == keys.CMD:
            assert isinstance(msg, VelocityCommand)
            return self._on_cmd(msg, now)
        raise Reject("unknown_key", key)

    def _want(self, topic: str) -> bool:
        return self.sink.wants(topic)

    def _on_frame(self, f: CameraFrame, now: float) -> list[Record]:
        t, ns = f.stamp, _ns(now)
        out: list[Record] = []
        if f.pose is not None:  # a camera without truth: the pose comes from sim/truth only
            out.append(Record(TF, scene.transforms(t, f.pose, f.camera_height), ns))
            if self._want(POSE):
                out.append(Record(POSE, scene.robot_pose(t, f.pose), ns))
        h, w = f.depth.shape
        if self._want(CALIBRATION):
            out.append(Record(CALIBRATION, scene.calibration(t, w, h, f.intrinsics), ns))
        if f.rgb is not None and self._want(CAMERA):
            fmt = self.cfg.image_format
            data = draw.encode(f.rgb, fmt, self.cfg.jpeg_quality)
            out.append(Record(CAMERA, scene.compressed(t, scene.CAMERA, data, fmt), ns))
        if f.pose is not None:
            self._track("odometry", f.episode_id, f.pose)
        return out + self._trajectory(t, now)

    def _on_guidance(self, g: Guidance, now: float) -> list[Record]:
        self._guidance = g
        out = []
        if self._want(COSTMAP):
            img = draw.costmap_rgb(
                g.instances, g.instance_ids, g.distances, g.outlier, self.cfg.costmap_scale
            )
            data = draw.encode(img, "png")
            out.append(
                Record(COSTMAP, scene.compressed(g.stamp, scene.CAMERA, data, "png"), _ns(now))
            )
        if g.goal_object >= 0 and g.goal_object != self.goal_object:
            self.goal_object = g.goal_object  # the planner's goal when no Goal was seen here
        self.subgoal = g.subgoal_node
        return out + self._path_records(g.stamp, now)

    def _on_waypoints(self, wp: Waypoints, now: float) -> list[Record]:
        self._waypoints = wp
        ns = _ns(now)
        out = []
        if self._want(WAYPOINTS):
            out.append(
                Record(WAYPOINTS, scene.scene(scene.waypoints_entity(wp.stamp, wp.waypoints)), ns)
            )
        if self._want(INTENT):
            out.append(
                Record(
                    INTENT, scene.scene(scene.intent_entity(wp.stamp, wp.intent, wp.fallback)), ns
                )
            )
        return out

    def _on_cmd(self, c: VelocityCommand, now: float) -> list[Record]:
        t, ns = c.stamp, _ns(now)
        out = []
        if self._want(WAYPOINTS):
            entity = scene.executed_entity(t, c.raw_waypoint, c.refined_waypoint, c.stopped)
            out.append(Record(WAYPOINTS, scene.scene(entity), ns))
        if c.bev is not None:
            if self._want(BEV_IMAGE):
                wps = self._waypoints.waypoints if self._waypoints is not None else None
                refined = None if c.stopped else c.refined_waypoint
                img = draw.bev_rgb(
                    c.bev, self.geometry, self.cfg.bev_scale, wps, c.raw_waypoint, refined
                )
                out.append(
                    Record(
                        BEV_IMAGE,
                        scene.compressed(t, scene.ROBOT, draw.encode(img, "png"), "png"),
                        ns,
                    )
                )
            if self._want(BEV_GRID):
                cell = self.geometry.cell(c.bev.shape[0])
                grid = scene.bev_grid(
                    t, draw.bev_grid_rgba(c.bev), cell, self.cfg.bev_behind, self.cfg.bev_lateral
                )
                out.append(Record(BEV_GRID, grid, ns))
        if self._want(STATUS):
            out.append(Record(STATUS, self._status(c, now), ns))
        return out

    def _status(self, c: VelocityCommand, now: float) -> dict[str, Any]:
        wp, g = self._waypoints, self._guidance
        return {
            "seq": c.seq,
            "stamp": c.stamp,
            "age_ms": round((now - c.stamp) * 1e3, 3) if c.stamp > _EPOCH_2001 else None,
            "v": c.v,
            "w": c.w,
            "stopped": c.stopped,
            "refined": c.refined,
            "reason": c.reason,
            "intent_deg": math.degrees(math.atan2(wp.intent[1], wp.intent[0])) if wp else 0.0,
            "intent_source": wp.intent_source if wp else "",
            "fallback": wp.fallback if wp else False,
            "method": wp.method if wp else "",
            "subgoal_from": g.subgoal_from if g else "",
            "subgoal_node": g.subgoal_node if g else -1,
            "remaining": g.remaining if g else 0.0,
            "goal_object": self.goal_object,
            "path_nodes": len(self.path),
        }

    # -- pose history ------------------------------------------------------------------------
    def _track(self, which: str, episode: str, pose: tuple[float, float, float]) -> None:
        traj = self._traj[which]
        if episode != self._episode[which]:  # a new episode starts a new trajectory
            self._episode[which] = episode
            traj.clear()
        xy = (float(pose[0]), float(pose[1]))
        if not traj or math.dist(traj[-1], xy) >= self.cfg.trajectory_min_step:
            traj.append(xy)

    def _trajectory(self, t: float, now: float) -> list[Record]:
        if now - self._traj_sent < 1.0 / self.cfg.trajectory_hz or not self._want(TRAJECTORY):
            return []
        self._traj_sent = now
        entities = [
            scene.trajectory_entity(t, name, np.array(traj), colour)
            for name, traj, colour in (
                ("odometry", self._traj["odometry"], scene.TRAJECTORY),
                ("truth", self._traj["truth"], scene.TRUTH),
            )
            if traj
        ]
        return [Record(TRAJECTORY, scene.scene(*entities), _ns(now))] if entities else []

    # -- map, goal and path ------------------------------------------------------------------
    def _load_map(self, path: str) -> bool:
        if self.graph is not None and self.graph.path == str(path):
            return True
        try:
            self.graph = MapGraph.load(path)
        except MapError as e:
            self.graph, self.map_error = None, str(e)
            log.error("service=viz map error=%s (no graph shown)", e)
            return False
        self.map_error, self._graph_sent, self._path_key = "", -math.inf, None
        log.info("service=viz map=%s nodes=%d", path, self.graph.topo.num_nodes)
        return True

    def _on_goal(self, goal: Goal, now: float) -> list[Record]:
        path = goal.map_path or (self.graph.path if self.graph else None) or self.cfg.map_path
        self.goal_object = int(goal.object_id)
        if path is None:
            raise Reject("no_map", f"goal {goal.object_id}: no map_path and no IR_VIZ_MAP_PATH")
        if not self._load_map(path):
            raise Reject("map_error", self.map_error)
        return self._graph_records(goal.stamp, now)

    def _graph_records(self, t: float, now: float) -> list[Record]:
        """The whole graph (sent rarely) plus the current path."""
        if self.graph is None:
            return []
        self._graph_sent = now
        self._path_key = None
        out = []
        if self._want(GRAPH):
            out.append(Record(GRAPH, scene.scene(scene.graph_entity(t, self.graph.topo)), _ns(now)))
        return out + self._path_records(t, now)

    def _path_records(self, t: float, now: float) -> list[Record]:
        """The path from the subgoal to the goal, re-sent only when it changed."""
        if self.graph is None or not self._want(PATH):
            return []
        key = (self.graph.path, self.goal_object, self.subgoal)
        if key == self._path_key:
            return []
        self._path_key = key
        try:
            self.path = self.graph.path_to_goal(self.subgoal, self.goal_object)
        except MapError as e:  # the goal is not in this map: show the graph without a path
            self.path = []
            if self.map_error != str(e):
                self.map_error = str(e)
                log.warning("service=viz %s (no path shown)", e)
        goals = (
            self.graph.goal_nodes(self.goal_object) if self.goal_object >= 0 else np.zeros(0, int)
        )
        entity = scene.path_entity(t, self.graph.topo, self.path, goals, self.subgoal)
        return [Record(PATH, scene.scene(entity), _ns(now))]


# Lock-step runs stamp frames with simulated seconds from 0: no wall-clock age to show.
_EPOCH_2001 = 978_307_200.0


def _ns(t: float) -> int:
    return int(t * 1e9)
