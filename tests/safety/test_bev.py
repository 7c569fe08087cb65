"""BEV grid from synthetic depth: geometry of free/obstacle cells, height band, inflation."""

from __future__ import annotations

import numpy as np
import pytest

from services.safety.synthetic import Box, default_intrinsics, render_depth
from shared.bev import FREE, INFLATED, OBSTACLE, UNKNOWN, BevBuilder, GridSpec, disk_kernel

INTR = default_intrinsics()


def build(boxes, **kw):
    return BevBuilder().build(render_depth(boxes, intrinsics=INTR, **kw), INTR, 0.4)


def cell_state(bev, x: float, y: float) -> int:
    r, c, inside = bev.spec.to_cell(np.array([x]), np.array([y]))
    assert inside[0]
    return int(bev.state[r[0], c[0]])


def test_grid_spec_cells_and_centres_agree() -> None:
    spec = GridSpec()
    assert spec.shape == (90, 120)
    cx, cy = spec.centers()
    r, c, inside = spec.to_cell(cx, cy)
    assert inside.all()
    assert np.array_equal(r, np.broadcast_to(np.arange(90)[:, None], (90, 120)))
    assert np.array_equal(c, np.broadcast_to(np.arange(120)[None, :], (90, 120)))
    with pytest.raises(ValueError, match="cell"):
        GridSpec(cell=0.0)


def test_empty_floor_is_free_in_view_unknown_behind() -> None:
    bev = build([])
    assert cell_state(bev, 1.0, 0.0) == FREE
    assert cell_state(bev, 3.5, 0.5) == FREE
    assert cell_state(bev, 1.0, 2.5) == UNKNOWN  # 68 deg off-axis: outside the 120 deg view
    assert cell_state(bev, -0.3, 0.0) == UNKNOWN
    assert not (bev.state == OBSTACLE).any()
    assert not bev.blocked[bev.spec.to_cell(np.array([0.1]), np.array([0.0]))[:2]][0]


def test_box_front_face_is_obstacle_and_grown_by_the_radius() -> None:
    bev = build([Box(1.5, 2.0, -0.3, 0.3)])
    assert cell_state(bev, 1.48, 0.0) == OBSTACLE
    assert cell_state(bev, 1.48, 0.28) == OBSTACLE
    assert cell_state(bev, 1.35, 0.0) == INFLATED
    assert cell_state(bev, 1.0, 0.0) == FREE
    assert cell_state(bev, 1.48, 0.7) == FREE
    assert cell_state(bev, 1.8, 0.0) == UNKNOWN  # hidden behind its own front face
    # Everything within the radius of an obstacle cell is in core.
    obst_x = bev.obstacle_xy
    cx, cy = bev.spec.centers()
    near = np.zeros(bev.spec.shape, bool)
    for x, y in obst_x:
        near |= np.hypot(cx - x, cy - y) <= 0.18
    assert bev.core[near].all()


def test_height_band() -> None:
    # A tall box blocks; a 1.5 cm mat is floor; 3 cm already touches the sim base (0.03 m).
    assert (
        cell_state(build([Box(1.0, 1.5, -0.5, 0.5, top=2.0)], ceiling=None), 0.98, 0.0) == OBSTACLE
    )
    assert not (build([Box(1.0, 1.5, -0.5, 0.5, top=0.015)]).state == OBSTACLE).any()
    assert cell_state(build([Box(1.0, 1.5, -0.5, 0.5, top=0.03)]), 1.02, 0.0) == OBSTACLE


def test_overhang_above_the_robot_does_not_block() -> None:
    # Seen from below, a ceiling at 0.5 m (above 0.35 + 0.1) is not an obstacle.
    bev = build([], ceiling=0.5)
    assert not (bev.state == OBSTACLE).any()
    assert cell_state(bev, 1.0, 0.0) == FREE


def test_disk_kernel_radius_rounds_up() -> None:
    k = disk_kernel(0.18, 0.05)
    assert k.shape == (9, 9) and k[4].sum() == 9 and k[0, 4] == 1 and k[0, 0] == 0


def test_bad_depth_shape_is_an_error() -> None:
    with pytest.raises(ValueError, match="depth"):
        BevBuilder().build(np.zeros((2, 3, 4), np.float32), INTR, 0.4)


def test_invalid_depth_pixels_are_unknown_not_free() -> None:
    depth = render_depth([], intrinsics=INTR)
    depth[:, :] = np.nan
    bev = BevBuilder().build(depth, INTR, 0.4)
    assert (bev.state == UNKNOWN).all()
    assert bev.blocked[bev.spec.to_cell(np.array([1.0]), np.array([0.0]))[:2]][0]
