"""Geodesic expert: shortest paths on the scene's free space inflated by the robot radius.

A 16-connected grid graph (axis, diagonal and knight moves, none cutting a blocked corner)
searched with scipy's Dijkstra; knight moves keep grid paths within ~3% of Euclidean length.
The distance to an object is the distance to its goal region: the reachable free cells within
`goal_radius` (1 m) of the object's footprint with a clear line to it, the success region of
the benchmark.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.sparse.csgraph import dijkstra

from services.sim.occupancy import Grid, inflate, occupancy_grid, paint_geom
from services.sim.shapes import Scene
from shared.grid import chain_to, grid_graph


class Geodesic:
    """Geodesic distances and shortest paths in one scene (fields cached per source)."""

    def __init__(
        self,
        scene: Scene,
        resolution: float = 0.05,
        robot_radius: float = 0.18,
        goal_radius: float = 1.0,
    ):
        self.scene, self.resolution, self.robot_radius, self.goal_radius = (
            scene,
            resolution,
            robot_radius,
            goal_radius,
        )
        self.occupancy: Grid = occupancy_grid(scene, resolution)
        blocked = inflate(self.occupancy.occupied, robot_radius, resolution)
        self.free = ~blocked
        self.graph, self.node = grid_graph(self.free, resolution)
        self.cells = np.argwhere(self.free)  # node index -> (row, col)
        # nearest free cell of every cell, to snap poses that sit in an inflated margin
        _, idx = ndimage.distance_transform_edt(blocked, return_indices=True)
        self._snap_rows, self._snap_cols = idx[0], idx[1]
        self.clearance = ndimage.distance_transform_edt(~self.occupancy.occupied) * resolution
        self._fields: dict[tuple, np.ndarray] = {}

    # -- helpers ----------------------------------------------------------------------------
    def node_of(self, xy: np.ndarray | tuple[float, float]) -> int:
        """Graph node of the free cell nearest to xy."""
        r, c = self.occupancy.to_cell(np.asarray(xy, dtype=np.float64)[:2])[0]
        return int(self.node[self._snap_rows[r, c], self._snap_cols[r, c]])

    def xy_of(self, nodes: np.ndarray) -> np.ndarray:
        return self.occupancy.to_world(self.cells[np.asarray(nodes)])

    def _field(self, key: tuple, sources: np.ndarray) -> np.ndarray:
        """Distance of every node to the nearest of `sources` (cached)."""
        if key not in self._fields:
            self._fields[key] = dijkstra(self.graph, directed=False, indices=sources, min_only=True)
        return self._fields[key]

    def goal_region(self, object_id: int) -> np.ndarray:
        """Node indices of the free cells within goal_radius of the object's footprint that see
        it: a straight segment to the nearest footprint cell crosses no other obstacle, so a
        cell on the far side of a wall the object stands against is not "at the goal"."""
        mask = Grid(np.zeros_like(self.free), self.occupancy.origin, self.resolution)
        for g in self.scene.object_by_id(object_id).geoms:
            paint_geom(mask, g, robot_top=np.inf)
        dist, (near_r, near_c) = ndimage.distance_transform_edt(~mask.occupied, return_indices=True)
        rows, cols = np.nonzero((dist * self.resolution <= self.goal_radius) & self.free)
        tr, tc = near_r[rows, cols], near_c[rows, cols]
        t = np.linspace(0.0, 1.0, 2 + int(np.ceil(self.goal_radius / self.resolution)))[:, None]
        sr = np.rint(rows + t * (tr - rows)).astype(np.intp)  # (samples, cells)
        sc = np.rint(cols + t * (tc - cols)).astype(np.intp)
        blockers = self.occupancy.occupied & ~mask.occupied
        sees = ~blockers[sr, sc].any(axis=0)
        return self.node[rows[sees], cols[sees]]

    # -- public API -------------------------------------------------------------------------
    def distance_field(self, goal_xy: tuple[float, float]) -> np.ndarray:
        """(rows, cols) geodesic metres from every cell to goal_xy; inf where blocked/unreachable."""
        return self._to_grid(
            self._field(("xy", self.node_of(goal_xy)), np.array([self.node_of(goal_xy)]))
        )

    def object_distance_field(self, object_id: int) -> np.ndarray:
        """(rows, cols) geodesic metres to the object's goal region."""
        return self._to_grid(self._object_nodes_field(object_id))

    def _object_nodes_field(self, object_id: int) -> np.ndarray:
        key = ("obj", object_id)
        if key not in self._fields:
            region = self.goal_region(object_id)
            self._fields[key] = (
                np.full(len(self.cells), np.inf) if len(region) == 0 else self._field(key, region)
            )
        return self._fields[key]

    def _to_grid(self, per_node: np.ndarray) -> np.ndarray:
        out = np.full(self.free.shape, np.inf)
        out[self.free] = per_node
        return out

    def distance(self, a_xy: tuple[float, float], b_xy: tuple[float, float]) -> float:
        b = self.node_of(b_xy)
        return float(self._field(("xy", b), np.array([b]))[self.node_of(a_xy)])

    def distance_to_object(self, xy: tuple[float, float], object_id: int) -> float:
        """Geodesic metres from xy to the goal region of the object (0 inside it)."""
        return float(self._object_nodes_field(object_id)[self.node_of(xy)])

    def path(self, a_xy: tuple[float, float], b_xy: tuple[float, float]) -> np.ndarray:
        """(N, 2) world xy of the shortest path from a to b (cell centres, a first)."""
        return self._path_to_nodes(self.node_of(a_xy), np.array([self.node_of(b_xy)]))

    def path_to_object(self, a_xy: tuple[float, float], object_id: int) -> np.ndarray:
        """(N, 2) shortest path from a into the object's goal region."""
        return self._path_to_nodes(self.node_of(a_xy), self.goal_region(object_id))

    def _path_to_nodes(self, a: int, targets: np.ndarray) -> np.ndarray:
        dist, pred = dijkstra(self.graph, directed=False, indices=a, return_predecessors=True)
        if len(targets) == 0 or not np.isfinite(dist[targets]).any():
            raise ValueError(
                f"scene {self.scene.seed}: no free path from {self.xy_of([a])[0].round(2).tolist()} to the target"
            )
        return self.xy_of(np.array(chain_to(pred, int(targets[np.argmin(dist[targets])]))))


def path_length(xy: np.ndarray) -> float:
    return float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else 0.0
