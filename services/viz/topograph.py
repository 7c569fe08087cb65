"""The object graph as the viewer needs it: the map file, and the planned path from the
planner's current subgoal node to the goal object. The planner publishes only its subgoal,
so the path is recomputed with the planner's own planning code (shared.topoplan), one
Dijkstra per goal, cached."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shared.mapfile import load_map
from shared.topomap import TopoMap
from shared.topoplan import Plan, adjacency, plan_to_object


class MapGraph:
    """One loaded map with its adjacency and a plan per goal object."""

    def __init__(self, topo: TopoMap, path: str) -> None:
        self.topo = topo
        self.path = path
        self.adj = adjacency(topo.num_nodes, topo.edge_src, topo.edge_dst, topo.edge_weight)
        self._plans: dict[int, Plan] = {}

    @staticmethod
    def load(path: str | Path) -> MapGraph:
        """MapError naming the file when missing or unreadable."""
        return MapGraph(load_map(path), str(path))

    def goal_nodes(self, goal_object: int) -> np.ndarray:
        return self.topo.nodes_of_object(goal_object)

    def path_to_goal(self, start: int, goal_object: int) -> list[int]:
        """Nodes from `start` to the nearest node of `goal_object` (empty when `start` is no
        node of the map or cannot reach the goal); MapError when the goal is not in the map."""
        if not 0 <= start < self.topo.num_nodes or goal_object < 0:
            return []
        plan = self._plans.get(goal_object)
        if plan is None:
            plan = self._plans[goal_object] = plan_to_object(self.topo, goal_object, self.adj)
        return plan.path(start)
