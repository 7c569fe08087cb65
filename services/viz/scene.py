"""Builders of Foxglove messages (foxglove.messages) from plain numbers: frames, poses,
images, the BEV grid, waypoints, the intent arrow, trajectories, the object graph and path.

Frames: `world` (map/odometry), `robot` (x forward, y left, z up; world -> robot from the
pose), `camera` (optical: x right, y down, z forward, at the camera height above `robot`).
"""

from __future__ import annotations

import math

import numpy as np
from foxglove import messages as fm

from shared.topomap import TopoMap

WORLD, ROBOT, CAMERA = "world", "robot", "camera"
# Robot -> optical frame: optical z = robot x, optical x = -robot y, optical y = -robot z.
OPTICAL = fm.Quaternion(x=-0.5, y=0.5, z=-0.5, w=0.5)

Rgba = tuple[float, float, float, float]
GRAPH_EDGE: Rgba = (0.35, 0.55, 0.9, 0.5)
SAME_OBJECT_EDGE: Rgba = (0.9, 0.3, 0.3, 0.6)
PATH: Rgba = (0.1, 1.0, 0.4, 1.0)
GOAL: Rgba = (1.0, 0.2, 1.0, 1.0)
SUBGOAL: Rgba = (1.0, 1.0, 0.1, 1.0)
TRAJECTORY: Rgba = (0.0, 0.9, 1.0, 1.0)
TRUTH: Rgba = (1.0, 0.6, 0.0, 0.8)
WAYPOINTS: Rgba = (1.0, 0.78, 0.0, 1.0)
RAW: Rgba = (1.0, 0.25, 0.25, 1.0)
REFINED: Rgba = (0.25, 1.0, 0.25, 1.0)
INTENT: Rgba = (0.1, 1.0, 0.1, 1.0)
FALLBACK: Rgba = (0.6, 0.6, 0.6, 1.0)
# 20 distinct colours for node objects (tab20), so one object's nodes share a colour.
_PALETTE = np.array(
    [
        (31, 119, 180), (174, 199, 232), (255, 127, 14), (255, 187, 120), (44, 160, 44),
        (152, 223, 138), (214, 39, 40), (255, 152, 150), (148, 103, 189), (197, 176, 213),
        (140, 86, 75), (196, 156, 148), (227, 119, 194), (247, 182, 210), (127, 127, 127),
        (199, 199, 199), (188, 189, 34), (219, 219, 141), (23, 190, 207), (158, 218, 229),
    ],
    np.float64,
) / 255.0  # fmt: skip


def stamp(t: float) -> fm.Timestamp:
    return fm.Timestamp.from_epoch_secs(max(0.0, float(t)))


def colour(c: Rgba) -> fm.Color:
    return fm.Color(r=c[0], g=c[1], b=c[2], a=c[3])


def yaw_quaternion(yaw: float) -> fm.Quaternion:
    return fm.Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def point(x: float, y: float, z: float = 0.0) -> fm.Point3:
    return fm.Point3(x=float(x), y=float(y), z=float(z))


def pose(x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> fm.Pose:
    return fm.Pose(
        position=fm.Vector3(x=float(x), y=float(y), z=float(z)), orientation=yaw_quaternion(yaw)
    )


def transforms(
    t: float, robot_pose: tuple[float, float, float], camera_height: float
) -> fm.FrameTransforms:
    """world -> robot from the pose, robot -> camera (optical) at the camera height."""
    x, y, yaw = robot_pose
    ts = stamp(t)
    return fm.FrameTransforms(
        transforms=[
            fm.FrameTransform(
                timestamp=ts,
                parent_frame_id=WORLD,
                child_frame_id=ROBOT,
                translation=fm.Vector3(x=float(x), y=float(y), z=0.0),
                rotation=yaw_quaternion(float(yaw)),
            ),
            fm.FrameTransform(
                timestamp=ts,
                parent_frame_id=ROBOT,
                child_frame_id=CAMERA,
                translation=fm.Vector3(x=0.0, y=0.0, z=float(camera_height)),
                rotation=OPTICAL,
            ),
        ]
    )


def robot_pose(t: float, p: tuple[float, float, float]) -> fm.PoseInFrame:
    return fm.PoseInFrame(timestamp=stamp(t), frame_id=WORLD, pose=pose(p[0], p[1], yaw=p[2]))


def compressed(t: float, frame_id: str, data: bytes, fmt: str) -> fm.CompressedImage:
    return fm.CompressedImage(timestamp=stamp(t), frame_id=frame_id, data=data, format=fmt)


def calibration(
    t: float, width: int, height: int, intrinsics: tuple[float, float, float, float]
) -> fm.CameraCalibration:
    fx, fy, cx, cy = (float(v) for v in intrinsics)
    return fm.CameraCalibration(
        timestamp=stamp(t),
        frame_id=CAMERA,
        width=int(width),
        height=int(height),
        distortion_model="plumb_bob",
        D=[0.0] * 5,
        K=[fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        P=[fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    )


def bev_grid(t: float, rgba: np.ndarray, cell: float, behind: float, lateral: float) -> fm.Grid:
    """RGBA cells from `draw.bev_grid_rgba` ((rows along +y, columns along +x, 4)), the
    corner at (-behind, -lateral) in the robot frame, just above the floor."""
    rows, cols = rgba.shape[:2]
    u8 = fm.PackedElementFieldNumericType.Uint8
    return fm.Grid(
        timestamp=stamp(t),
        frame_id=ROBOT,
        pose=pose(-behind, -lateral, 0.01),
        column_count=cols,
        cell_size=fm.Vector2(x=cell, y=cell),
        row_stride=cols * 4,
        cell_stride=4,
        fields=[
            fm.PackedElementField(name=name, offset=i, type=u8)
            for i, name in enumerate(("red", "green", "blue", "alpha"))
        ],
        data=rgba.tobytes(),
    )


def _line(
    kind: fm.LinePrimitiveLineType, pts: list[fm.Point3], c: Rgba, thickness: float, indices=None
) -> fm.LinePrimitive:
    return fm.LinePrimitive(
        type=kind,
        pose=pose(0.0, 0.0),
        thickness=thickness,
        scale_invariant=True,
        points=pts,
        color=colour(c),
        indices=list(indices) if indices is not None else [],
    )


def _sphere(x: float, y: float, z: float, size: float, c: Rgba) -> fm.SpherePrimitive:
    return fm.SpherePrimitive(
        pose=pose(x, y, z), size=fm.Vector3(x=size, y=size, z=size), color=colour(c)
    )


def entity(t: float, frame_id: str, eid: str, **primitives) -> fm.SceneEntity:
    return fm.SceneEntity(
        timestamp=stamp(t), frame_id=frame_id, id=eid, frame_locked=True, **primitives
    )


def waypoints_entity(t: float, wps: np.ndarray) -> fm.SceneEntity:
    """The controller's waypoints (robot frame) as a strip from the robot with dots."""
    xy = [(0.0, 0.0)] + [(float(x), float(y)) for x, y in wps[:, :2]]
    pts = [point(x, y, 0.02) for x, y in xy]
    return entity(
        t,
        ROBOT,
        "predicted",
        lines=[_line(fm.LinePrimitiveLineType.LineStrip, pts, WAYPOINTS, 2.0)],
        spheres=[_sphere(x, y, 0.02, 0.05, WAYPOINTS) for x, y in xy[1:]],
    )


def executed_entity(
    t: float, raw: tuple[float, float], refined: tuple[float, float], stopped: bool
) -> fm.SceneEntity:
    """The waypoint the safety layer was given (red) and the one it drove to (green)."""
    spheres = [_sphere(raw[0], raw[1], 0.05, 0.12, RAW)]
    if not stopped:
        spheres.append(_sphere(refined[0], refined[1], 0.05, 0.14, REFINED))
    return entity(t, ROBOT, "executed", spheres=spheres)


def intent_entity(t: float, vector: tuple[float, float], fallback: bool) -> fm.SceneEntity:
    yaw = math.atan2(vector[1], vector[0])
    arrow = fm.ArrowPrimitive(
        pose=pose(0.0, 0.0, 0.45, yaw),
        shaft_length=0.6,
        shaft_diameter=0.04,
        head_length=0.2,
        head_diameter=0.1,
        color=colour(FALLBACK if fallback else INTENT),
    )
    return entity(t, ROBOT, "intent", arrows=[arrow])


def trajectory_entity(t: float, eid: str, xy: np.ndarray, c: Rgba) -> fm.SceneEntity:
    pts = [point(x, y, 0.03) for x, y in xy]
    return entity(t, WORLD, eid, lines=[_line(fm.LinePrimitiveLineType.LineStrip, pts, c, 2.0)])


def graph_entity(t: float, topo: TopoMap) -> fm.SceneEntity:
    """Every node (a sphere, coloured by object) and edge (lines; same-object links red)."""
    p = topo.node_point
    pts = [point(*row) for row in p]
    zero = topo.edge_weight == 0
    lines = []
    for mask, c in ((~zero, GRAPH_EDGE), (zero, SAME_OBJECT_EDGE)):
        if mask.any():
            idx = np.stack([topo.edge_src[mask], topo.edge_dst[mask]], axis=1).reshape(-1)
            lines.append(_line(fm.LinePrimitiveLineType.LineList, pts, c, 1.0, idx.tolist()))
    cols = _PALETTE[np.asarray(topo.node_instance) % len(_PALETTE)]
    spheres = [
        _sphere(*p[i], 0.08, (cols[i, 0], cols[i, 1], cols[i, 2], 0.9)) for i in range(len(p))
    ]
    return entity(t, WORLD, "graph", lines=lines, spheres=spheres)


def path_entity(
    t: float, topo: TopoMap, path: list[int], goal_nodes: np.ndarray, subgoal: int
) -> fm.SceneEntity:
    """The planned path (thick strip), its goal nodes and the current subgoal."""
    p = topo.node_point
    lines = []
    if len(path) >= 2:
        lines.append(
            _line(fm.LinePrimitiveLineType.LineStrip, [point(*p[n]) for n in path], PATH, 5.0)
        )
    spheres = [_sphere(*p[n], 0.2, GOAL) for n in goal_nodes.tolist()]
    if 0 <= subgoal < len(p):
        spheres.append(_sphere(*p[subgoal], 0.25, SUBGOAL))
    return entity(t, WORLD, "path", lines=lines, spheres=spheres)


def scene(*entities: fm.SceneEntity) -> fm.SceneUpdate:
    return fm.SceneUpdate(entities=list(entities))
