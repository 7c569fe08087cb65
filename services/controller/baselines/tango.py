"""TANGO: a BEV traversability grid from depth (about 10 x 10 m, 0.125 m
cells, obstacles grown by the robot radius), the sub-goal = the deepest pixel of the
lowest-cost instance projected into the grid, the grid shortest path to it, and steering
along that path; RoboHop when the grid has no free path."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import dijkstra

from services.controller.baselines import path_waypoints
from services.controller.baselines.robohop import robohop_waypoints
from shared.bev import BevBuilder, BevParams, GridSpec
from shared.grid import chain_to, grid_graph
from shared.messages import CameraFrame, Guidance

TANGO_GRID = GridSpec(cell=0.125, forward=10.0, behind=0.25, lateral=5.0)


@dataclass
class TangoResult:
    waypoints: np.ndarray  # (10, 4)
    fallback: bool  # True when RoboHop steered
    goal_xy: tuple[float, float] | None = None


class Tango:
    def __init__(self, robot_radius: float = 0.18) -> None:
        self.builder = BevBuilder(
            BevParams(
                spec=TANGO_GRID, max_range=10.0, robot_radius=robot_radius, inflation_margin=0.0
            )
        )

    def subgoal_pixel(self, g: Guidance, frame: CameraFrame) -> tuple[float, float] | None:
        """Robot-frame (x, y) of the deepest pixel of the lowest-distance valid instance."""
        d = np.asarray(g.distances, np.float64)
        valid = np.isfinite(d) & (d < g.outlier)
        if not valid.any():
            return None
        target = g.instance_ids[int(np.argmin(np.where(valid, d, np.inf)))]
        h, w = g.instances.shape
        sy, sx = frame.depth.shape[0] / h, frame.depth.shape[1] / w
        rows, cols = np.nonzero(g.instances == target)
        v = (rows * sy + sy / 2).astype(int).clip(0, frame.depth.shape[0] - 1)
        u = (cols * sx + sx / 2).astype(int).clip(0, frame.depth.shape[1] - 1)
        depth = frame.depth[v, u].astype(np.float64)
        ok = np.isfinite(depth) & (depth > 0)
        if not ok.any():
            return None
        k = int(np.argmax(np.where(ok, depth, -1)))
        fx, _fy, cx, _cy = frame.intrinsics
        z = depth[k]
        return float(z), float(-(u[k] - cx) * z / fx)

    def plan(self, g: Guidance, frame: CameraFrame) -> TangoResult:
        goal = self.subgoal_pixel(g, frame)
        bev = self.builder.build(frame.depth, frame.intrinsics, frame.camera_height)
        free = ~bev.blocked
        sp = bev.spec
        start_rc = sp.to_cell(np.array([0.0]), np.array([0.0]))
        sr, sc = int(start_rc[0][0]), int(start_rc[1][0])
        free[sr, sc] = True  # the robot stands where it stands
        if goal is None or free.sum() < 2:
            return TangoResult(robohop_waypoints(g), True, goal)
        graph, node = grid_graph(free, sp.cell)
        dist, pred = dijkstra(graph, indices=node[sr, sc], return_predecessors=True)
        reach = np.isfinite(dist)
        cx, cy = sp.centers()
        # Nearest reachable cell to the projected sub-goal.
        nodes = node[free]
        gx, gy = cx[free], cy[free]
        cand = reach[nodes]
        if not cand.any():
            return TangoResult(robohop_waypoints(g), True, goal)
        d2 = np.where(cand, (gx - goal[0]) ** 2 + (gy - goal[1]) ** 2, np.inf)
        target = int(nodes[int(np.argmin(d2))])
        if target == node[sr, sc]:
            return TangoResult(robohop_waypoints(g), True, goal)
        path = chain_to(pred, target)
        flat_x, flat_y = np.zeros(len(nodes)), np.zeros(len(nodes))
        flat_x[nodes], flat_y[nodes] = gx, gy
        xy = np.stack([flat_x[path], flat_y[path]], axis=1)
        return TangoResult(path_waypoints(xy), False, goal)
