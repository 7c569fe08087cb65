"""Per-frame guidance from a cached Plan (paper §III-B): distance per visible instance, the
sub-goal node, the 2-hop node and the intent angle. Pure numpy, no messages."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from shared.geometry import bearing, wrap_angle
from shared.topomap import TopoMap
from shared.topoplan import NO_NODE, Plan

SubgoalFrom = Literal["matched", "localized", "none"]


@dataclass
class FrameGuidance:
    distances: list[float]  # per visible instance, `outlier` when unmatched / unreachable
    subgoal_node: int
    next_node: int
    angle: float  # intent phi in the robot frame (bias included); 0 when not valid
    intent_valid: bool
    subgoal_from: SubgoalFrom
    remaining: float  # d(n_sub): topological distance left from the sub-goal node


def _argmin_node(plan: Plan, nodes: np.ndarray) -> int:
    if nodes.size == 0:
        return NO_NODE
    d = plan.distance[nodes]
    if not np.isfinite(d).any():
        return NO_NODE
    return int(nodes[int(np.argmin(d))])  # ties: the first listed (stable, deterministic)


def _localized_subgoal(
    topo: TopoMap, plan: Plan, localized_images: Sequence[int], widen: int
) -> int:
    """argmin d over the nodes of the localised images; when those hold no reachable node (a
    map image that saw only walls), widen to the images 1, 2, ... `widen` away, nearest first."""
    imgs = np.array([i for i in localized_images if 0 <= i < topo.num_images], np.int64)
    reachable = np.isfinite(plan.distance)
    if imgs.size == 0 or not reachable.any():
        return NO_NODE
    gap = np.abs(topo.node_image[:, None].astype(np.int64) - imgs[None, :]).min(axis=1)
    radius = gap[reachable].min()
    if radius > widen:
        return NO_NODE
    return _argmin_node(plan, np.flatnonzero(reachable & (gap == radius)))


def frame_guidance(
    topo: TopoMap,
    plan: Plan,
    matched_nodes: Sequence[Sequence[int]],
    localized_images: Sequence[int],
    pose: tuple[float, float, float],
    outlier: float,
    bias: float = 0.0,
    widen: int = 3,
    target: Literal["node", "route"] = "node",
    lookahead: float = 1.0,
) -> FrameGuidance:
    """Guidance for one frame. When no matched node reaches the goal (the Opposite task: the
    camera sees nothing the teach run saw), n_sub comes from the nodes of the localised map
    images instead (the nearest images with nodes when those have none),
    reported as subgoal_from="localized"."""
    distances: list[float] = []
    for nodes in matched_nodes:
        d = plan.distance[np.asarray(nodes, np.int64)] if len(nodes) else np.empty(0)
        d = d[np.isfinite(d)]
        distances.append(float(d.min()) if d.size else float(outlier))

    matched = np.unique(np.array([n for nodes in matched_nodes for n in nodes], np.int64))
    sub, source = _argmin_node(plan, matched), "matched"
    if sub == NO_NODE:
        sub, source = _localized_subgoal(topo, plan, localized_images, widen), "localized"
    if sub == NO_NODE:
        return FrameGuidance(distances, NO_NODE, NO_NODE, 0.0, False, "none", 0.0)

    nxt = plan.two_hop(sub)
    # At a goal node there is no strictly closer node: point at the goal node itself.
    aim = nxt if nxt != NO_NODE else sub
    x, y = topo.node_point[aim, :2]
    if target == "route":
        x, y = route_point(topo, localized_images, pose, (float(x), float(y)), lookahead)
    angle = wrap_angle(bearing(pose, float(x), float(y)) + bias)
    return FrameGuidance(distances, sub, nxt, angle, True, source, float(plan.distance[sub]))


def route_point(
    topo: TopoMap,
    localized_images: Sequence[int],
    pose: tuple[float, float, float],
    aim: tuple[float, float],
    lookahead: float,
    window: int = 10,
) -> tuple[float, float]:
    """`aim` (the 2-hop node's point) moved onto the teach run: among the map images within
    `window` of the localised one whose camera stood between `lookahead` and 3 * `lookahead`
    from the robot and nearer `aim` than the robot is, the one nearest `aim`. The teach run drove there, so a
    straight line to it goes through the door the route took rather than through the wall
    between the robot and the node. `aim` itself when no image qualifies."""
    locs = [i for i in localized_images if 0 <= i < topo.num_images]
    if not locs:
        return aim
    idx = np.arange(max(0, locs[0] - window), min(topo.num_images, locs[0] + window + 1))
    xy = topo.image_poses[idx, :2]
    r = np.hypot(xy[:, 0] - pose[0], xy[:, 1] - pose[1])
    gap = np.hypot(xy[:, 0] - aim[0], xy[:, 1] - aim[1])
    # only positions that bring the robot nearer the node: never a step back along the route
    ok = (
        (r >= lookahead)
        & (r <= 3 * lookahead)
        & (gap < math.hypot(aim[0] - pose[0], aim[1] - pose[1]))
    )
    if not ok.any():
        return aim
    x, y = xy[ok][int(np.argmin(gap[ok]))]
    return float(x), float(y)


def goal_direction(topo: TopoMap, plan: Plan, pose: tuple[float, float, float]) -> float:
    """The `goal` intent source: bearing to the goal object's mean ground-plane point."""
    x, y = topo.node_point[plan.goal_nodes, :2].mean(axis=0)
    return bearing(pose, float(x), float(y))


def max_finite(values: np.ndarray) -> float:
    f = values[np.isfinite(values)]
    return float(f.max()) if f.size else 0.0
