"""HM3D-like building instances of a version 2 plan: wall segments, doors, frames, windows.

As in HM3D, every part of the building is its own instance: each room side's wall is cut into
segments of at most MAX_SEGMENT metres (one slab per room side, so the two faces of a partition
are two instances), each doorway has two jambs, a lintel and an open leaf standing against the
wall beside the gap (so it does not block the way), and outer walls carry windows. The wall
slabs' footprints are exactly the scene's blocking walls.
"""

from __future__ import annotations

import math

import numpy as np

from services.sim.layouts_v2 import EDGE_EPS, Plan
from services.sim.shapes import Box2, Door, Geom, Room, SceneObject

HALF_T = 0.05  # half the wall thickness: each room side owns the half on its side
MAX_SEGMENT = 2.5
JAMB_W, JAMB_T = 0.06, 0.14  # a jamb stands 0.02 proud of either wall face
LEAF_T = 0.04
WALL_RGBA = (1.0, 1.0, 1.0, 1.0)  # the wall texture carries the colour
FRAME_RGBA = (0.92, 0.9, 0.85, 1.0)
LEAF_RGBA = (0.62, 0.45, 0.3, 1.0)
GLASS_RGBA = (0.55, 0.7, 0.85, 1.0)

Side = tuple[str, float, float, float, tuple[int, int]]  # axis, fixed, lo, hi, inward normal


def room_sides(room: Room) -> list[Side]:
    b = room.bounds
    return [
        ("x", b.ymin, b.xmin, b.xmax, (0, 1)),
        ("x", b.ymax, b.xmin, b.xmax, (0, -1)),
        ("y", b.xmin, b.ymin, b.ymax, (1, 0)),
        ("y", b.xmax, b.ymin, b.ymax, (-1, 0)),
    ]


def _along(door: Door) -> tuple[float, float]:
    """(coordinate along the wall, fixed coordinate of the wall line) of a door centre."""
    x, y = door.center
    return (x, y) if door.axis == "x" else (y, x)


def subtract(lo: float, hi: float, cuts: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Parts of [lo, hi] outside every (a, b) in `cuts`, longer than EDGE_EPS."""
    pieces, cursor = [], lo
    for a, b in sorted(cuts):
        if a > cursor:
            pieces.append((cursor, min(a, hi)))
        cursor = max(cursor, b)
    if hi > cursor:
        pieces.append((cursor, hi))
    return [(a, b) for a, b in pieces if b - a > EDGE_EPS]


def door_gaps(side: Side, doors: list[Door]) -> list[tuple[float, float]]:
    axis, fixed, lo, hi, _ = side
    gaps = []
    for d in doors:
        c, f = _along(d)
        if d.axis == axis and abs(f - fixed) < EDGE_EPS and lo < c < hi:
            gaps.append((c - d.width / 2, c + d.width / 2))
    return gaps


def _box(
    axis: str,
    fixed: float,
    a: float,
    b: float,
    n: tuple[int, int],
    t0: float,
    t1: float,
    z0: float,
    z1: float,
    rgba: tuple[float, float, float, float],
) -> Geom:
    """Box spanning a..b along the wall and t0..t1 off the wall line towards normal n."""
    s = n[1] if axis == "x" else n[0]
    c0, c1 = sorted((fixed + s * t0, fixed + s * t1))
    along, across = ((a + b) / 2, (b - a) / 2), ((c0 + c1) / 2, (c1 - c0) / 2)
    if axis == "x":
        return Geom(
            "box", (along[0], across[0], (z0 + z1) / 2), (along[1], across[1], (z1 - z0) / 2), rgba
        )
    return Geom(
        "box", (across[0], along[0], (z0 + z1) / 2), (across[1], along[1], (z1 - z0) / 2), rgba
    )


def _part(category: str, geoms: list[Geom], yaw: float = 0.0) -> SceneObject:
    """Instance record (id 0 until the scene numbers it) whose extents bound its geoms."""
    lo = np.min([[g.pos[i] - g.size[i] for i in range(3)] for g in geoms], axis=0)
    hi = np.max([[g.pos[i] + g.size[i] for i in range(3)] for g in geoms], axis=0)
    centre = (lo + hi) / 2
    return SceneObject(
        0,
        category,
        (float(centre[0]), float(centre[1])),
        tuple(float(v) for v in hi - lo),
        yaw,
        tuple(geoms),
    )


def _yaw(n: tuple[int, int]) -> float:
    return math.atan2(n[1], n[0])


def wall_segments(plan: Plan, height: float) -> list[SceneObject]:
    """Each room side minus its door gaps, cut into equal segments <= MAX_SEGMENT metres."""
    parts = []
    for room in plan.rooms:
        for side in room_sides(room):
            axis, fixed, lo, hi, n = side
            for a, b in subtract(lo, hi, door_gaps(side, plan.doors)):
                k = max(1, math.ceil((b - a) / MAX_SEGMENT - 1e-9))
                edges = np.linspace(a, b, k + 1)
                for s0, s1 in zip(edges[:-1], edges[1:], strict=True):
                    g = _box(
                        axis, fixed, float(s0), float(s1), n, 0.0, HALF_T, 0.0, height, WALL_RGBA
                    )
                    parts.append(_part("wall", [g], _yaw(n)))
    return parts


def _leaf_place(plan: Plan, door: Door) -> tuple[Side, int, float]:
    """(room side, direction along the wall, free length) where the open leaf rests: beside the
    gap, in a non-hall room when one has room for it, else wherever the wall is longest."""
    c, _ = _along(door)
    g0, g1 = c - door.width / 2, c + door.width / 2
    options = []
    for name in sorted(door.rooms, key=lambda r: r in plan.halls):
        for side in room_sides(plan.room(name)):
            if not door_gaps(side, [door]):
                continue
            pieces = subtract(side[2], side[3], door_gaps(side, plan.doors))
            for direction in (-1, 1):
                edge = g0 if direction < 0 else g1
                for a, b in pieces:
                    if abs((b if direction < 0 else a) - edge) < EDGE_EPS:
                        options.append((side, direction, b - a - HALF_T - 0.02))
    if not options:
        raise ValueError(f"door at {door.center} width {door.width}: no wall beside its gap")
    want = door.width - 2 * JAMB_W
    for opt in options:
        if opt[2] >= want:
            return opt
    return max(options, key=lambda o: o[2])


def door_parts(plan: Plan, door: Door, wall_height: float, door_height: float) -> list[SceneObject]:
    """Two jambs, a lintel and an open leaf against the wall beside the gap."""
    c, fixed = _along(door)
    g0, g1 = c - door.width / 2, c + door.width / 2
    ax, n = door.axis, ((0, 1) if door.axis == "x" else (1, 0))
    jt = JAMB_T / 2
    parts = [
        _part(
            "door_frame",
            [_box(ax, fixed, g0, g0 + JAMB_W, n, -jt, jt, 0.0, door_height, FRAME_RGBA)],
        ),
        _part(
            "door_frame",
            [_box(ax, fixed, g1 - JAMB_W, g1, n, -jt, jt, 0.0, door_height, FRAME_RGBA)],
        ),
        _part(
            "door_lintel",
            [_box(ax, fixed, g0, g1, n, -HALF_T, HALF_T, door_height, wall_height, FRAME_RGBA)],
        ),
    ]
    side, direction, free = _leaf_place(plan, door)
    length = max(0.3, min(door.width - 2 * JAMB_W, free))
    a, b = (g0 - length, g0) if direction < 0 else (g1, g1 + length)
    t0 = HALF_T + 0.015
    leaf = _box(ax, fixed, a, b, side[4], t0, t0 + LEAF_T, 0.01, door_height - 0.02, LEAF_RGBA)
    parts.append(_part("door", [leaf], _yaw(side[4])))
    return parts


def outer_parts(plan: Plan, side: Side, room: Room) -> list[tuple[float, float]]:
    """Parts of a room side that face no other room (outer walls)."""
    axis, fixed, lo, hi, _ = side
    shared = []
    for other in plan.rooms:
        if other is room:
            continue
        for o_axis, o_fixed, o_lo, o_hi, _ in room_sides(other):
            if o_axis == axis and abs(o_fixed - fixed) < EDGE_EPS:
                shared.append((o_lo, o_hi))
    return subtract(lo, hi, shared)


def windows(rng: np.random.Generator, plan: Plan) -> list[SceneObject]:
    """Thin framed panes on the outer walls of rooms (not halls), sill at 0.8-1.0 m."""
    parts = []
    for room in plan.rooms:
        if room.name in plan.halls:
            continue
        for side in room_sides(room):
            axis, fixed, _, _, n = side
            for a, b in outer_parts(plan, side, room):
                if b - a < 1.8 or rng.random() < 0.25:
                    continue
                w = float(rng.uniform(0.8, min(1.6, b - a - 0.8)))
                c = float(rng.uniform(a + 0.4 + w / 2, b - 0.4 - w / 2))
                z0, h = float(rng.uniform(0.8, 1.0)), float(rng.uniform(0.9, 1.3))
                frame = _box(
                    axis,
                    fixed,
                    c - w / 2,
                    c + w / 2,
                    n,
                    HALF_T,
                    HALF_T + 0.03,
                    z0,
                    z0 + h,
                    FRAME_RGBA,
                )
                glass = _box(
                    axis,
                    fixed,
                    c - w / 2 + 0.05,
                    c + w / 2 - 0.05,
                    n,
                    HALF_T,
                    HALF_T + 0.04,
                    z0 + 0.05,
                    z0 + h - 0.05,
                    GLASS_RGBA,
                )
                parts.append(_part("window", [frame, glass], _yaw(n)))
    return parts


def building(
    rng: np.random.Generator, plan: Plan, wall_height: float, door_height: float
) -> tuple[list[SceneObject], list[Box2]]:
    """(building instances, blocking wall boxes) of `plan`; instance ids are still 0."""
    walls = wall_segments(plan, wall_height)
    parts = list(walls)
    for door in plan.doors:
        if door.kind == "door":
            parts += door_parts(plan, door, wall_height, door_height)
    parts += windows(rng, plan)
    return parts, [w.geoms[0].footprint() for w in walls]
