"""The object graph as the viewer needs it: the map file, and the planned path from the
planner's current subgoal node to the goal object.

The planner does not publish its path, only the subgoal; the path is recomputed here with
one Dijkstra per goal. Weight-0 edges (one object seen in two images) are given a tiny
positive weight so a sparse matrix cannot drop them; the path is for display, so that
cannot matter.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from shared.mapfile import load_map
from shared.topomap import MapError, TopoMap

_ZERO_WEIGHT = 1e-9


class MapGraph:
    """One loaded map with its undirected adjacency and a predecessor array per goal."""

    def __init__(self, topo: TopoMap, path: str) -> None:
        self.topo = topo
        self.path = path
        self.adj = _adjacency(topo)
        self._toward: dict[int, np.ndarray] = {}  # goal object -> next node toward it

    @staticmethod
    def load(path: str | Path) -> MapGraph:
        """MapError naming the file when missing or unreadable."""
        return MapGraph(load_map(path), str(path))

    def goal_nodes(self, goal_object: int) -> np.ndarray:
        return self.topo.nodes_of_object(goal_object)

    def _toward_goal(self, goal_object: int) -> np.ndarray:
        toward = self._toward.get(goal_object)
        if toward is None:
            goals = self.goal_nodes(goal_object)
            if goals.size == 0:
                raise MapError(f"goal object {goal_object} is not in map {self.path}")
            _, pred = dijkstra(
                self.adj, directed=False, indices=goals, min_only=True, return_predecessors=True
            )[:2]
            toward = pred.astype(np.int64)
            self._toward[goal_object] = toward
        return toward

    def path_to_goal(self, start: int, goal_object: int) -> list[int]:
        """Nodes from `start` to the nearest node of `goal_object` (empty when `start` is no
        node of the map or cannot reach the goal)."""
        if not 0 <= start < self.topo.num_nodes or goal_object < 0:
            return []
        toward = self._toward_goal(goal_object)
        goals = set(self.goal_nodes(goal_object).tolist())
        out = [start]
        while out[-1] not in goals:
            nxt = int(toward[out[-1]])
            if nxt < 0 or len(out) > self.topo.num_nodes:
                return []
            out.append(nxt)
        return out


def _adjacency(topo: TopoMap) -> sp.csr_array:
    """Upper-triangular CSR with the smallest weight per node pair (duplicates would be
    summed by the COO conversion otherwise); self loops dropped."""
    n = topo.num_nodes
    a = np.minimum(topo.edge_src, topo.edge_dst).astype(np.int64)
    b = np.maximum(topo.edge_src, topo.edge_dst).astype(np.int64)
    w = np.maximum(topo.edge_weight.astype(np.float64), _ZERO_WEIGHT)
    keep = a != b
    a, b, w = a[keep], b[keep], w[keep]
    by_weight = np.argsort(w, kind="stable")
    _, first = np.unique((a * n + b)[by_weight], return_index=True)
    pick = by_weight[first]
    return sp.csr_array((w[pick], (a[pick], b[pick])), shape=(n, n))
