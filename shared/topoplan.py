"""Shortest topological distance to the goal: one Dijkstra from the goal nodes over the
reversed graph (scipy.sparse.csgraph), cached per (map, goal) by the caller.

Zero-weight edges (same object in two images) must survive: the CSR matrix is built by hand
so they stay *explicit stored zeros* (scipy treats them as edges); duplicates are reduced to
their minimum first, because scipy's coo->csr conversion would sum them.

`normalise_distances` is the per-image min-max normalisation of those distances that the
controller's costmap encodes and every view of it (viz, step panels) shows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from shared.topomap import MapError, TopoMap

NO_NODE = -1


def adjacency(n: int, src: np.ndarray, dst: np.ndarray, weight: np.ndarray) -> sp.csr_array:
    """Symmetric (undirected) CSR adjacency with explicit zeros kept; min weight per pair."""
    s = np.concatenate([src, dst]).astype(np.int64)
    d = np.concatenate([dst, src]).astype(np.int64)
    w = np.concatenate([weight, weight]).astype(np.float64)
    keep = s != d  # self loops carry no information
    s, d, w = s[keep], d[keep], w[keep]
    order = np.lexsort((w, d, s))  # per (s, d) the smallest weight comes first
    s, d, w = s[order], d[order], w[order]
    first = np.ones(s.size, bool)
    first[1:] = (s[1:] != s[:-1]) | (d[1:] != d[:-1])
    s, d, w = s[first], d[first], w[first]
    indptr = np.zeros(n + 1, np.int64)
    np.add.at(indptr, s + 1, 1)
    indptr = np.cumsum(indptr)
    # Direct (data, indices, indptr) construction: no summing, no zero elimination.
    return sp.csr_array((w, d, indptr), shape=(n, n))


@dataclass
class Plan:
    """d(n) for every node and the next node toward the goal (predecessor in the reversed
    graph); `goal_nodes` are all nodes of the goal object."""

    goal_object: int
    goal_nodes: np.ndarray
    distance: np.ndarray  # (N,) float64, inf when unreachable
    toward_goal: np.ndarray  # (N,) int32, NO_NODE at goal nodes / unreachable

    def path(self, node: int) -> list[int]:
        """Nodes from `node` to its goal node (empty when unreachable)."""
        if not np.isfinite(self.distance[node]):
            return []
        out = [node]
        while self.toward_goal[out[-1]] != NO_NODE:
            out.append(int(self.toward_goal[out[-1]]))
        return out

    def two_hop(self, node: int) -> int:
        """First node on the path from `node` whose d is strictly smaller than d(node)
        (paper eq. 3): skips the zero-weight duplicates of the same object. NO_NODE when
        `node` is unreachable or already a goal node."""
        d0 = self.distance[node]
        if not np.isfinite(d0):
            return NO_NODE
        n = node
        while self.toward_goal[n] != NO_NODE:
            n = int(self.toward_goal[n])
            if self.distance[n] < d0:
                return n
        return NO_NODE


def plan_on(adj: sp.csr_array, goal_nodes: np.ndarray, goal_object: int = -1) -> Plan:
    """One multi-source Dijkstra from the goal nodes over the reversed graph (adj transposed):
    distance[n] = shortest path n -> nearest goal node."""
    goal_nodes = np.asarray(goal_nodes, np.int64)
    if goal_nodes.size == 0:
        raise MapError(f"goal object {goal_object}: no map node; pick an object seen while mapping")
    reversed_adj = adj.T.tocsr()  # explicit zeros survive transposition
    dist, pred, _ = dijkstra(
        reversed_adj, directed=True, indices=goal_nodes, return_predecessors=True, min_only=True
    )
    pred = pred.astype(np.int32)
    pred[pred < 0] = NO_NODE
    return Plan(int(goal_object), goal_nodes, dist, pred)


def plan_to_object(topo: TopoMap, goal_object: int, adj: sp.csr_array | None = None) -> Plan:
    """Plan to every node of instance id `goal_object`; MapError naming the goal and map when
    the object is not in the map."""
    goal_nodes = topo.nodes_of_object(goal_object)
    if goal_nodes.size == 0:
        known = np.unique(topo.node_instance)
        raise MapError(
            f"goal object {goal_object} is not in map {topo.source or '<memory>'} "
            f"({known.size} objects: {known[:20].tolist()}{' ...' if known.size > 20 else ''})"
        )
    if adj is None:
        adj = adjacency(topo.num_nodes, topo.edge_src, topo.edge_dst, topo.edge_weight)
    return plan_on(adj, goal_nodes, goal_object)


# Normalised value given to outliers: outside the [0, 1] range of valid distances so the
# lowest-frequency pair (monotonic over [0, 1]) separates it from every valid distance.
OUTLIER_NORM = 1.5


def normalise_distances(distances: np.ndarray, outlier: float) -> np.ndarray:
    """Min-max normalise valid distances to [0, 1]; outliers (>= outlier, non-finite) -> OUTLIER_NORM.

    The nearest visible instance maps to 0 and the farthest valid one to 1; when all valid
    distances are equal they all map to 0 (each is as good as the best).
    """
    d = np.asarray(distances, dtype=np.float64).reshape(-1)
    is_outlier = ~np.isfinite(d) | (d >= outlier)
    out = np.full(d.shape, OUTLIER_NORM, dtype=np.float64)
    valid = d[~is_outlier]
    if valid.size:
        lo, hi = valid.min(), valid.max()
        span = hi - lo
        out[~is_outlier] = (valid - lo) / span if span > 0 else 0.0
    return out
