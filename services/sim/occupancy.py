"""True occupancy of a scene on a metric grid: what blocks a robot of a given height.

Rows index y, columns index x; cell (i, j) has its centre at
(origin_x + (j + 0.5) * resolution, origin_y + (i + 0.5) * resolution).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from services.sim.shapes import Box2, Geom, Scene

ROBOT_TOP = 0.35  # metres: geoms starting above this (table tops) do not block the base


@dataclass(frozen=True)
class Grid:
    occupied: np.ndarray  # bool (rows, cols), True = blocked
    origin: tuple[float, float]
    resolution: float

    def to_cell(self, xy: np.ndarray) -> np.ndarray:
        """(N, 2) world xy -> (N, 2) integer (row, col), clipped into the grid."""
        xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        col = np.floor((xy[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        row = np.floor((xy[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        rows, cols = self.occupied.shape
        return np.stack([np.clip(row, 0, rows - 1), np.clip(col, 0, cols - 1)], axis=1)

    def to_world(self, cells: np.ndarray) -> np.ndarray:
        """(N, 2) (row, col) -> (N, 2) world xy of the cell centres."""
        cells = np.atleast_2d(cells)
        x = self.origin[0] + (cells[:, 1] + 0.5) * self.resolution
        y = self.origin[1] + (cells[:, 0] + 0.5) * self.resolution
        return np.stack([x, y], axis=1)


def empty_grid(bounds: Box2, resolution: float, pad: float = 0.5) -> Grid:
    origin = (bounds.xmin - pad, bounds.ymin - pad)
    cols = int(np.ceil((bounds.width + 2 * pad) / resolution))
    rows = int(np.ceil((bounds.height + 2 * pad) / resolution))
    return Grid(np.zeros((rows, cols), dtype=bool), origin, resolution)


def paint_box(grid: Grid, box: Box2) -> None:
    """Mark every cell the rectangle overlaps (conservative)."""
    r = grid.resolution
    j0 = int(np.floor((box.xmin - grid.origin[0]) / r))
    j1 = int(np.ceil((box.xmax - grid.origin[0]) / r))
    i0 = int(np.floor((box.ymin - grid.origin[1]) / r))
    i1 = int(np.ceil((box.ymax - grid.origin[1]) / r))
    rows, cols = grid.occupied.shape
    grid.occupied[max(i0, 0) : min(i1, rows), max(j0, 0) : min(j1, cols)] = True


def paint_disc(grid: Grid, x: float, y: float, radius: float) -> None:
    r = grid.resolution
    box = Box2(x - radius, y - radius, x + radius, y + radius)
    j0, i0 = (
        max(int(np.floor((box.xmin - grid.origin[0]) / r)), 0),
        max(int(np.floor((box.ymin - grid.origin[1]) / r)), 0),
    )
    j1 = min(int(np.ceil((box.xmax - grid.origin[0]) / r)), grid.occupied.shape[1])
    i1 = min(int(np.ceil((box.ymax - grid.origin[1]) / r)), grid.occupied.shape[0])
    if i1 <= i0 or j1 <= j0:
        return
    cx = grid.origin[0] + (np.arange(j0, j1) + 0.5) * r
    cy = grid.origin[1] + (np.arange(i0, i1) + 0.5) * r
    inside = (cx[None, :] - x) ** 2 + (cy[:, None] - y) ** 2 <= (radius + r / 2) ** 2
    grid.occupied[i0:i1, j0:j1] |= inside


def paint_geom(grid: Grid, geom: Geom, robot_top: float = ROBOT_TOP) -> None:
    if geom.zmin >= robot_top:
        return
    if geom.kind == "box":
        paint_box(grid, geom.footprint())
    else:
        paint_disc(grid, geom.pos[0], geom.pos[1], geom.size[0])


def occupancy_grid(scene: Scene, resolution: float = 0.05, robot_top: float = ROBOT_TOP) -> Grid:
    """Walls, building parts (version 2: jambs, door leaves) and every furniture primitive that
    reaches below `robot_top`; outside the rooms is blocked."""
    grid = empty_grid(scene.bounds, resolution)
    for wall in scene.walls:
        paint_box(grid, wall)
    for obj in (*scene.building, *scene.objects):
        for geom in obj.geoms:
            paint_geom(grid, geom, robot_top)
    np.logical_or(grid.occupied, ~_inside_mask(scene, grid), out=grid.occupied)
    return grid


def _inside_mask(scene: Scene, grid: Grid) -> np.ndarray:
    """Cells inside some room (the outside of the apartment counts as blocked)."""
    mask = np.zeros_like(grid.occupied)
    tmp = Grid(mask, grid.origin, grid.resolution)
    for room in scene.rooms:
        paint_box(tmp, room.bounds)
    return mask


def inflate(occupied: np.ndarray, radius: float, resolution: float) -> np.ndarray:
    """Cells whose centre is closer than `radius` to a blocked cell centre are blocked too."""
    clearance = ndimage.distance_transform_edt(~occupied) * resolution
    return clearance < radius + 0.5 * resolution
