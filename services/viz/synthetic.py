"""Synthetic inputs for the viz tests and benchmark: a small object map and one camera
frame's worth of stack messages (frame, guidance, waypoints, command with a BEV), with the
shapes the real services send (320x240 camera, 60x80 costmap, 45x60 BEV)."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from shared.bev import FREE, INFLATED, OBSTACLE, UNKNOWN
from shared.conventions import COSTMAP_SHAPE, IMAGE_SHAPE, N_WAYPOINTS, WAYPOINT_SPACING
from shared.mapfile import save_map
from shared.messages import CameraFrame, Goal, Guidance, VelocityCommand, Waypoints
from shared.topomap import PackedMasks, TopoMap

OBJECTS = (10, 11, 12, 13)  # instance ids; the last is the goal
GOAL_OBJECT = OBJECTS[-1]
BEV_SHAPE = (45, 60)  # the safety service's default grid, downsampled by 2


def tiny_map(images: int = 3) -> TopoMap:
    """Every object seen in every image at a slightly different point: intra-image edges
    along the row of objects, weight-0 links between one object's nodes in adjacent images."""
    shape = (24, 32)
    nodes = [(t, obj) for t in range(images) for obj in OBJECTS]
    point = np.array(
        [
            (2.0 * k + 0.1 * t, 1.0 + 0.05 * t, 0.5)
            for t, k in ((t, OBJECTS.index(o)) for t, o in nodes)
        ]
    )
    masks = []
    for _t, obj in nodes:
        m = np.zeros(shape, bool)
        c = 2 + 7 * OBJECTS.index(obj)
        m[8:16, c : c + 5] = True
        masks.append(m)
    src, dst, weight = [], [], []
    per = len(OBJECTS)
    for t in range(images):
        for k in range(per - 1):
            src.append(t * per + k)
            dst.append(t * per + k + 1)
            weight.append(2.0)
        if t + 1 < images:
            for k in range(per):
                src.append(t * per + k)
                dst.append((t + 1) * per + k)
                weight.append(0.0)
    return TopoMap(
        node_image=np.array([t for t, _ in nodes], np.int32),
        node_instance=np.array([o for _, o in nodes], np.int32),
        node_point=point.astype(np.float64),
        node_center=np.zeros((len(nodes), 2), np.float32),
        node_area=np.array([m.sum() for m in masks], np.int32),
        masks=PackedMasks.pack(masks),
        edge_src=np.array(src, np.int32),
        edge_dst=np.array(dst, np.int32),
        edge_weight=np.array(weight, np.float64),
        image_poses=np.array([(0.2 * t, 0.0, 0.0) for t in range(images)], np.float64),
        image_shape=shape,
        intrinsics=(16.0, 16.0, 15.5, 11.5),
        camera_height=1.3,
        scene_seed=0,
    )


def write_map(path: str | Path) -> Path:
    return save_map(tiny_map(), path)


def _instances(shape: tuple[int, int]) -> np.ndarray:
    """Floor below, one vertical band per object above."""
    h, w = shape
    inst = np.full(shape, 2, np.int32)
    inst[h // 2 :] = 1
    band = w // (len(OBJECTS) + 1)
    for k, obj in enumerate(OBJECTS):
        inst[h // 4 : h // 2, band * k + band // 2 : band * (k + 1)] = obj
    return inst


def _texture(shape: tuple[int, int], seed: int = 0) -> np.ndarray:
    """Colour gradients plus blurred noise: JPEG costs about what it costs on a rendered
    room (a plain gradient would compress to almost nothing)."""
    h, w = shape
    rng = np.random.default_rng(seed)
    u = np.linspace(0.0, 255.0, w, dtype=np.float32)[None, :, None]
    v = np.linspace(0.0, 255.0, h, dtype=np.float32)[:, None, None]
    base = np.concatenate(np.broadcast_arrays(u + 0 * v, v + 0 * u, 128 + 0 * u * v), axis=2)
    noise = cv2.GaussianBlur(rng.normal(0.0, 60.0, (h, w, 3)).astype(np.float32), (5, 5), 1.5)
    return np.ascontiguousarray(np.clip(base + noise, 0, 255).astype(np.uint8))


_RGB = _texture(IMAGE_SHAPE)


def frame(
    seq: int, stamp: float, pose: tuple[float, float, float], robot_id: str = ""
) -> CameraFrame:
    fx = (IMAGE_SHAPE[1] / 2) / math.tan(math.radians(60.0))
    rgb = np.roll(_RGB, seq * 4, axis=1)  # moves, so JPEG cannot reuse anything
    return CameraFrame(
        robot_id=robot_id,
        seq=seq,
        stamp=stamp,
        rgb=rgb,
        depth=np.full(IMAGE_SHAPE, 2.0, np.float32),
        instances=_instances(IMAGE_SHAPE),
        intrinsics=(fx, fx, IMAGE_SHAPE[1] / 2 - 0.5, IMAGE_SHAPE[0] / 2 - 0.5),
        pose=pose,
        episode_id="synthetic",
    )


def guidance(seq: int, stamp: float, robot_id: str = "", subgoal: int = 0) -> Guidance:
    inst = _instances(COSTMAP_SHAPE)
    ids = sorted(int(i) for i in np.unique(inst))
    dist = [1000.0 if i < OBJECTS[0] else float(6 - 2 * OBJECTS.index(i)) for i in ids]
    return Guidance(
        robot_id=robot_id,
        seq=seq,
        stamp=stamp,
        instances=inst,
        instance_ids=ids,
        distances=dist,
        outlier=1000.0,
        max_distance=6.0,
        subgoal_node=subgoal,
        next_node=subgoal + 1,
        intent=(math.cos(0.3), math.sin(0.3)),
        intent_valid=True,
        subgoal_from="matched",
        remaining=6.0,
        goal_object=GOAL_OBJECT,
    )


def waypoints(seq: int, stamp: float, robot_id: str = "", curve: float = 0.3) -> Waypoints:
    s = WAYPOINT_SPACING * np.arange(1, N_WAYPOINTS + 1)
    heading = curve * s / s[-1]
    wp = np.stack([s * np.cos(heading), s * np.sin(heading), np.cos(heading), np.sin(heading)], 1)
    return Waypoints(
        robot_id=robot_id,
        seq=seq,
        stamp=stamp,
        waypoints=wp.astype(np.float32),
        intent=(math.cos(curve), math.sin(curve)),
        intent_source="planner",
    )


def bev() -> np.ndarray:
    b = np.full(BEV_SHAPE, FREE, np.uint8)
    b[:5] = UNKNOWN
    b[10:14, 20:26] = INFLATED
    b[11:13, 22:24] = OBSTACLE
    return b


def command(seq: int, stamp: float, robot_id: str = "", stopped: bool = False) -> VelocityCommand:
    return VelocityCommand(
        robot_id=robot_id,
        seq=seq,
        stamp=stamp,
        v=0.0 if stopped else 0.4,
        w=0.0 if stopped else 0.2,
        raw_waypoint=(2.0, 0.3),
        refined_waypoint=(1.9, 0.1),
        refined=True,
        stopped=stopped,
        reason="stale_waypoints" if stopped else "clear",
        bev=bev(),
    )


def goal(stamp: float, map_path: str | None, robot_id: str = "") -> Goal:
    return Goal(robot_id=robot_id, stamp=stamp, object_id=GOAL_OBJECT, map_path=map_path)
