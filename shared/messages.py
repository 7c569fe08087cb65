"""Versioned pydantic v2 models for every message of the runtime (docs/architecture.md).

Arrays are plain numpy arrays (`Array` fields); the codec puts them on the wire as dtype +
shape + raw bytes. Models validate shapes and dtypes so a malformed message is rejected at
the edge, before any logic sees it.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, InstanceOf, model_validator

from shared import clock

# Every message class has its own (major, minor) schema version. Compatibility rule: a minor
# bump only adds optional fields (with defaults); a reader accepts any minor of its major,
# ignoring fields newer than it knows and defaulting fields an older writer lacks. Anything
# else (a field removed, renamed or retyped) is a major bump, and a reader refuses a message
# of another major with an error naming both versions.
DEFAULT_SCHEMA = (1, 0)

Vec2 = tuple[float, float]
Pose = tuple[float, float, float]  # x, y, yaw (world, metres / radians)


# checked by pydantic-core itself (an isinstance in Rust, no Python call per field)
Array = InstanceOf[np.ndarray]


# `dtype.name` costs ~1.7 us a call and every decoded array is checked: the dtypes a field
# allows are looked up as dtype objects (~0.05 us), the name only for the rest
_ALLOWED: dict[str | tuple[str, ...], frozenset[np.dtype]] = {}


def check_array(
    name: str, a: np.ndarray | None, dtype: str | tuple[str, ...], ndim: int, shape=None
) -> None:
    """Raise ValueError naming the field when `a` has the wrong dtype, rank or shape."""
    if a is None:
        return
    allowed = _ALLOWED.get(dtype)
    dtypes = (dtype,) if isinstance(dtype, str) else dtype
    if allowed is None:
        allowed = _ALLOWED.setdefault(dtype, frozenset(np.dtype(d) for d in dtypes))
    if a.dtype not in allowed and a.dtype.name not in dtypes:
        raise ValueError(f"{name}: dtype {a.dtype.name}, expected {' or '.join(dtypes)}")
    if a.ndim != ndim:
        raise ValueError(f"{name}: shape {a.shape} has {a.ndim} dims, expected {ndim}")
    if shape is not None:
        for got, want in zip(a.shape, shape, strict=True):
            if want is not None and got != want:
                raise ValueError(f"{name}: shape {a.shape}, expected {shape}")


REGISTRY: dict[str, type[Message]] = {}


class Message(BaseModel):
    """Header every message carries. `stamp` is the originating camera frame's capture time;
    `sent` is set by the runtime when this stage publishes."""

    model_config = ConfigDict(arbitrary_types_allowed=True, extra="forbid", frozen=False)
    schema_name: ClassVar[str] = ""
    schema_version: ClassVar[tuple[int, int]] = DEFAULT_SCHEMA  # (major, minor), see above

    robot_id: str = ""  # injected by the runtime on publish (Bus.publish, InProcess.publish)
    seq: int = 0
    stamp: float = Field(default_factory=clock.now)
    sent: float = 0.0

    def __init_subclass__(cls, **kw: Any) -> None:
        super().__init_subclass__(**kw)
        cls.schema_name = cls.__name__
        REGISTRY[cls.__name__] = cls

    def header(self) -> dict[str, Any]:
        """Header fields to carry into a derived message."""
        return {"robot_id": self.robot_id, "seq": self.seq, "stamp": self.stamp}


class CameraFrame(Message):
    # 1.1: instances and pose may be absent: a camera as a real robot has (RGB + depth)
    schema_version: ClassVar[tuple[int, int]] = (1, 1)
    rgb: Array | None = None  # (H, W, 3) uint8
    depth: Array  # (H, W) float32 z-depth metres
    instances: Array | None = None  # (H, W) int32 instance ids (simulator truth)
    intrinsics: tuple[float, float, float, float]  # fx, fy, cx, cy
    camera_height: float = 0.4
    pose: Pose | None = None  # the camera's true pose (simulator truth)
    episode_id: str = ""

    @model_validator(mode="after")
    def _shapes(self) -> CameraFrame:
        check_array("depth", self.depth, ("float32", "float16"), 2)
        h, w = self.depth.shape
        check_array("instances", self.instances, "int32", 2, (h, w))
        check_array("rgb", self.rgb, "uint8", 3, (h, w, 3))
        return self


class PerceptionObjects(Message):
    schema_version: ClassVar[tuple[int, int]] = (1, 1)  # 1.1: heading_known
    instances: Array  # (h, w) int32 at costmap size
    instance_ids: list[int]
    matched_nodes: list[list[int]]
    pose: Pose = (0.0, 0.0, 0.0)
    localized_image: int = -1
    localized_images: list[int] = []
    # False while the robot's heading has not been measured yet this episode (estimated
    # perception before its first accepted yaw): an intent drawn from `pose` may point anywhere
    heading_known: bool = True

    @model_validator(mode="after")
    def _shapes(self) -> PerceptionObjects:
        check_array("instances", self.instances, "int32", 2)
        if len(self.matched_nodes) != len(self.instance_ids):
            raise ValueError(
                f"matched_nodes has {len(self.matched_nodes)} entries for "
                f"{len(self.instance_ids)} instance_ids"
            )
        return self


class Guidance(Message):
    schema_version: ClassVar[tuple[int, int]] = (1, 2)  # 1.1: plan_error; 1.2: heading_known
    instances: Array  # (h, w) int32 at costmap size
    instance_ids: list[int]
    distances: list[float]  # per instance; `outlier` when unmatched / unreachable
    outlier: float
    max_distance: float = 0.0
    subgoal_node: int = -1
    next_node: int = -1
    intent: Vec2 = (1.0, 0.0)
    intent_valid: bool = False
    subgoal_from: Literal["matched", "localized", "none"] = "none"
    remaining: float = 0.0
    goal_object: int = -1
    pose: Pose = (0.0, 0.0, 0.0)
    plan_error: str = ""  # non-empty: no plan (no map / goal), what is missing and the fix
    heading_known: bool = True  # PerceptionObjects.heading_known, carried on

    @model_validator(mode="after")
    def _shapes(self) -> Guidance:
        check_array("instances", self.instances, "int32", 2)
        if len(self.distances) != len(self.instance_ids):
            raise ValueError(
                f"distances has {len(self.distances)} entries for {len(self.instance_ids)} instance_ids"
            )
        return self


class Intent(Message):
    source: str
    angle: float  # radians, in `frame`
    frame: Literal["robot", "world"] = "robot"
    ttl_s: float = 1.0
    vector: Vec2 | None = None  # (cos, sin) in the robot frame when known


class IntentSelect(Message):
    source: str


class Goal(Message):
    object_id: int
    map_path: str | None = None


class Waypoints(Message):
    schema_version: ClassVar[tuple[int, int]] = (1, 1)  # 1.1: hold
    waypoints: Array  # (N, 4) float32: x, y, cos, sin in the robot frame
    intent: Vec2 = (1.0, 0.0)
    intent_source: str = "none"
    fallback: bool = False
    method: str = "intentreact"
    pose: Pose = (0.0, 0.0, 0.0)
    hold: str = ""  # non-empty: hold the robot still (why; e.g. the planner has no plan)

    @model_validator(mode="after")
    def _shapes(self) -> Waypoints:
        check_array("waypoints", self.waypoints, "float32", 2, (None, 4))
        if self.waypoints.shape[0] < 1:
            raise ValueError("waypoints: empty, expected at least one row")
        if not np.isfinite(self.waypoints).all():  # np.all(...) costs ~1.3 us more
            raise ValueError("waypoints: contains NaN or inf")
        return self


class VelocityCommand(Message):
    v: float
    w: float
    raw_waypoint: Vec2 = (0.0, 0.0)
    refined_waypoint: Vec2 = (0.0, 0.0)
    refined: bool = False
    stopped: bool = False
    reason: str = ""
    bev: Array | None = None  # (h, w) uint8 for visualisation

    @model_validator(mode="after")
    def _shapes(self) -> VelocityCommand:
        check_array("bev", self.bev, "uint8", 2)
        if not (math.isfinite(self.v) and math.isfinite(self.w)):
            raise ValueError(f"v={self.v}, w={self.w}: must be finite")
        return self


class Odometry(Message):
    """The base's own measure of its motion (`base/odom`): its pose in its odometry frame,
    integrated from its encoders since it started (the simulator: since the episode began),
    and the speeds it measured. `stamp` is when the pose held."""

    pose: Pose
    v: float = 0.0  # m/s
    w: float = 0.0  # rad/s
    episode_id: str = ""  # the simulator's episode; a real base leaves it empty

    @model_validator(mode="after")
    def _finite(self) -> Odometry:
        if not all(math.isfinite(x) for x in (*self.pose, self.v, self.w)):
            raise ValueError(f"pose={self.pose}, v={self.v}, w={self.w}: must be finite")
        return self


class SimTruth(Message):
    schema_version: ClassVar[tuple[int, int]] = (1, 1)  # 1.1: v, w
    pose: Pose
    geodesic_to_goal: float = 0.0
    initial_distance: float = 0.0  # d_0
    shortest: float = 0.0  # l: shortest geodesic path length of the episode
    travelled: float = 0.0  # p so far
    success: bool = False
    collisions: int = 0
    step: int = 0
    episode_id: str = ""
    done: bool = False
    v: float = 0.0  # m/s the base drove in the step that led here
    w: float = 0.0  # rad/s


class SimReset(Message):
    scene_seed: int
    task: str = "imitate"
    episode_index: int = 0
    heading_offset_deg: float | None = None  # rotate the start heading (the Opposite task)


class ServiceStats(Message):
    service: str
    received: int = 0
    published: int = 0
    rejected: dict[str, int] = {}
    latency_ms_p50: float = 0.0
    latency_ms_p99: float = 0.0
    uptime_s: float = 0.0
    extra: dict[str, Any] = {}
