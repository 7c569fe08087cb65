"""Bird's-eye-view traversability grid in the robot frame, built from one z-depth image.

Pixels are back-projected with the conventions of docs/architecture.md (forward = d,
left = -(u - cx) d / fx, up = h - (v - cy) d / fy). Floor-height points are free, points
in the robot's height band are obstacles. Because every pixel of one image column u lies on
the ground ray y = -(u - cx) / fx * x, each column is a range scan: the ground between the
nearest and farthest floor point seen in it, short of its nearest obstacle, is free.

Grid layout (image-like top view): row 0 is the farthest forward, column 0 the farthest
left; cell (r, c) covers x in (forward - (r+1) cell, forward - r cell], likewise for y.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

UNKNOWN, FREE, INFLATED, OBSTACLE = 0, 1, 2, 3  # codes of `Bev.state`


@dataclass(frozen=True)
class GridSpec:
    """Geometry of the robot-frame grid."""

    cell: float = 0.05
    forward: float = 4.0
    behind: float = 0.5
    lateral: float = 3.0

    def __post_init__(self) -> None:
        if self.cell <= 0 or self.forward <= 0 or self.lateral <= 0 or self.behind < 0:
            raise ValueError(f"GridSpec {self}: cell, forward, lateral must be > 0, behind >= 0")

    @property
    def shape(self) -> tuple[int, int]:
        return (
            int(round((self.forward + self.behind) / self.cell)),
            int(round(2 * self.lateral / self.cell)),
        )

    def to_cell(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Robot-frame points -> (row, col, inside) integer arrays; outside cells are clamped."""
        rows, cols = self.shape
        r = np.floor((self.forward - x) / self.cell).astype(np.intp)
        c = np.floor((self.lateral - y) / self.cell).astype(np.intp)
        inside = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
        return np.clip(r, 0, rows - 1), np.clip(c, 0, cols - 1), inside

    def centers(self) -> tuple[np.ndarray, np.ndarray]:
        """(x, y) of every cell centre, each of `shape`."""
        rows, cols = self.shape
        x = self.forward - (np.arange(rows) + 0.5) * self.cell
        y = self.lateral - (np.arange(cols) + 0.5) * self.cell
        return np.broadcast_to(x[:, None], (rows, cols)), np.broadcast_to(y[None, :], (rows, cols))


@dataclass(frozen=True)
class BevParams:
    spec: GridSpec = field(default_factory=GridSpec)
    pixel_stride: int = 2
    max_range: float = 4.5
    floor_tol: float = 0.02
    robot_height: float = 0.35
    height_margin: float = 0.1
    robot_radius: float = 0.18
    inflation_margin: float = 0.05
    blind_radius: float = 0.35


@dataclass
class Bev:
    """One traversability grid. `blocked`: the robot centre must not enter (obstacles grown
    by radius + margin, plus unknown cells outside the blind disc). `core`: obstacles grown
    by the radius alone — a centre there means contact. `obstacle_xy`: centres (robot frame)
    of the obstacle cells seen in this frame, for the memory."""

    spec: GridSpec
    state: np.ndarray  # (rows, cols) uint8 codes UNKNOWN/FREE/INFLATED/OBSTACLE
    blocked: np.ndarray  # (rows, cols) bool
    core: np.ndarray  # (rows, cols) bool
    obstacle_xy: np.ndarray  # (N, 2) float64


def disk_kernel(radius: float, cell: float) -> np.ndarray:
    """Binary disk of cells whose centre is within ceil(radius / cell) cells of the middle;
    rounding up keeps the grown obstacle at least `radius` away along the axes."""
    n = int(np.ceil(radius / cell - 1e-9))
    yy, xx = np.mgrid[-n : n + 1, -n : n + 1]
    return (xx * xx + yy * yy <= n * n).astype(np.uint8)


class BevBuilder:
    """Builds `Bev` grids; per-camera lookup tables are cached so a frame costs a few ms."""

    def __init__(self, params: BevParams | None = None) -> None:
        self.p = params or BevParams()
        sp = self.p.spec
        self._core_k = disk_kernel(self.p.robot_radius, sp.cell)
        self._band_k = disk_kernel(self.p.robot_radius + self.p.inflation_margin, sp.cell)
        cx, cy = sp.centers()
        self._cell_x, self._cell_y = np.ascontiguousarray(cx), np.ascontiguousarray(cy)
        self._near = np.hypot(cx, cy) <= self.p.blind_radius
        self._camera_key: tuple | None = None

    def _camera_tables(self, shape: tuple[int, int], intrinsics: tuple[float, ...]) -> None:
        key = (shape, tuple(float(v) for v in intrinsics))
        if key == self._camera_key:
            return
        fx, fy, cx, cy = key[1]
        s = self.p.pixel_stride
        us = np.arange(s // 2, shape[1], s, dtype=np.float64)
        vs = np.arange(s // 2, shape[0], s, dtype=np.float64)
        self._lateral = (-(us - cx) / fx).astype(np.float32)  # left per metre forward, per column
        self._vertical = (-(vs - cy) / fy).astype(np.float32)  # up per metre forward, per row
        # Column index (into the sampled columns) of every grid cell, and whether the cell
        # lies inside the horizontal field of view at all.
        with np.errstate(divide="ignore", invalid="ignore"):
            u = cx - fx * self._cell_y / self._cell_x
        col = np.rint((u - s // 2) / s)
        self._fov = (self._cell_x > 0) & (col >= 0) & (col < len(us))
        self._cell_col = np.clip(np.nan_to_num(col, nan=0), 0, len(us) - 1).astype(np.intp)
        self._camera_key = key

    def build(
        self,
        depth: np.ndarray,
        intrinsics: tuple[float, float, float, float],
        camera_height: float,
        remembered_xy: np.ndarray | None = None,
    ) -> Bev:
        """Grid from one (H, W) z-depth image; `remembered_xy` (N, 2) robot-frame obstacle
        points from earlier frames fill cells this frame does not see."""
        if depth.ndim != 2:
            raise ValueError(f"depth: shape {depth.shape}, expected (H, W)")
        p, sp = self.p, self.p.spec
        self._camera_tables(depth.shape, intrinsics)
        s = p.pixel_stride
        d = depth[s // 2 :: s, s // 2 :: s].astype(np.float32, copy=False)  # (h, w)
        valid = np.isfinite(d) & (d > 0.01) & (d <= p.max_range)
        d = np.where(valid, d, np.float32(0))
        z = np.float32(camera_height) + self._vertical[:, None] * d  # height above floor
        floor = valid & (np.abs(z) <= p.floor_tol)
        # Below-floor points mean a drop; treat them as obstacles too.
        obst = valid & (
            ((z > p.floor_tol) & (z <= p.robot_height + p.height_margin)) | (z < -p.floor_tol)
        )

        state = np.zeros(sp.shape, np.uint8)
        # Column scans: free between the first and last floor point, short of any obstacle.
        inf = np.float32(np.inf)
        near_floor = np.where(floor, d, inf).min(axis=0)
        far_floor = np.where(floor, d, -inf).max(axis=0)
        near_obst = np.where(obst, d, inf).min(axis=0)
        free_to = np.minimum(far_floor, near_obst)[self._cell_col]
        free_from = near_floor[self._cell_col]
        state[self._fov & (self._cell_x >= free_from - sp.cell) & (self._cell_x < free_to)] = FREE

        fx_, fy_ = d[floor], (self._lateral[None, :] * d)[floor]
        r, c, ok = sp.to_cell(fx_, fy_)
        state[r[ok], c[ok]] = FREE
        ox, oy = d[obst], (self._lateral[None, :] * d)[obst]
        r, c, ok = sp.to_cell(ox, oy)
        state[r[ok], c[ok]] = OBSTACLE
        seen_obst = state == OBSTACLE
        obstacle_xy = np.stack([self._cell_x[seen_obst], self._cell_y[seen_obst]], axis=1)

        if remembered_xy is not None and len(remembered_xy):
            r, c, ok = sp.to_cell(remembered_xy[:, 0], remembered_xy[:, 1])
            r, c = r[ok], c[ok]
            unseen = state[r, c] == UNKNOWN  # what the camera sees now wins over memory
            state[r[unseen], c[unseen]] = OBSTACLE

        return self._inflate(state, obstacle_xy)

    def _inflate(self, state: np.ndarray, obstacle_xy: np.ndarray) -> Bev:
        obst_u8 = (state == OBSTACLE).view(np.uint8)
        core = cv2.dilate(obst_u8, self._core_k).astype(bool)
        band = cv2.dilate(obst_u8, self._band_k).astype(bool)
        state[band & (state != OBSTACLE)] = INFLATED
        # Unseen ground right around the robot (under the camera's lowest ray) counts as free,
        # else the robot could never start; obstacles remembered there still block.
        blocked = band | ((state == UNKNOWN) & ~self._near)
        return Bev(self.p.spec, state, blocked, core, obstacle_xy)

    def filled(self, bev: Bev, free_xy: np.ndarray, obstacle_xy: np.ndarray, grow: int = 1) -> Bev:
        """`bev` with the cells it does not see filled from memory: robot-frame points seen
        free (each grown by `grow` cells, as the memory keeps a sparser lattice) and seen
        obstacles; a remembered obstacle wins over remembered floor. What `bev` sees stays."""
        sp = bev.spec
        if sp != self.p.spec:
            raise ValueError(f"bev grid {sp} is not this builder's {self.p.spec}")
        state = bev.state.copy()
        unseen = state == UNKNOWN
        mem = np.zeros(sp.shape, np.uint8)
        r, c, ok = sp.to_cell(free_xy[:, 0], free_xy[:, 1])
        mem[r[ok], c[ok]] = 1
        if grow > 0:
            mem = cv2.dilate(mem, np.ones((2 * grow + 1, 2 * grow + 1), np.uint8))
        state[unseen & mem.astype(bool)] = FREE
        r, c, ok = sp.to_cell(obstacle_xy[:, 0], obstacle_xy[:, 1])
        r, c = r[ok], c[ok]
        keep = unseen[r, c]
        state[r[keep], c[keep]] = OBSTACLE
        return self._inflate(state, bev.obstacle_xy)
