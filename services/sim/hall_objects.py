"""Corridor and hall objects of version 2 scenes: pictures, wall shelves, radiators, switches,
coat racks, benches, plants, cabinets, placed along the hall walls.

Version 1 corridors held one to three objects, so a map's nearby nodes often lay behind walls;
here every hall wall segment gets objects at about one per HALL_SPACING metres. Wall-mounted
ones hang above the robot, so they never block the way and always fit.
"""

from __future__ import annotations

import math

import numpy as np

from services.sim.furniture import (
    CATEGORIES,
    Category,
    LocalGeom,
    Placed,
    _box,
    _cyl,
    build_object,
    sample_dims,
)
from services.sim.shapes import SceneObject

HALL_SPACING = 1.5  # metres of hall wall per object (the target is <= 2)


def _picture(w: float, d: float, h: float) -> list[LocalGeom]:
    z = 1.45
    return [
        _box(0, 0, z, w / 2, d / 2, h / 2),
        _box(0, 0.005, z, w / 2 - 0.04, d / 2, h / 2 - 0.04),
    ]


def _wall_shelf(w: float, d: float, h: float) -> list[LocalGeom]:
    z0 = 1.35
    return [
        _box(0, 0, z0, w / 2, d / 2, 0.015),
        _box(0, 0, z0 + h, w / 2, d / 2, 0.015),
        _box(0, -d / 2 + 0.01, z0 + h / 2, w / 2, 0.01, h / 2),
    ]


def _radiator(w: float, d: float, h: float) -> list[LocalGeom]:
    z0 = 0.12
    fins = [
        _box(x, 0.0, z0 + h / 2, 0.012, d / 2, h / 2)
        for x in np.linspace(-w / 2 + 0.02, w / 2 - 0.02, 7)
    ]
    return [_box(0, -d / 4, z0 + h / 2, w / 2, d / 4, h / 2), *fins]


def _switch(w: float, d: float, h: float) -> list[LocalGeom]:
    return [_box(0, 0, 1.1, w / 2, d / 2, h / 2)]


def _coat_rack(w: float, d: float, h: float) -> list[LocalGeom]:
    return [
        _cyl(0, 0, 0.02, w / 2, 0.02),
        _cyl(0, 0, h / 2, 0.025, h / 2),
        ("sphere", (0, 0, h - 0.1), (0.12, 0.0, 0.0)),
    ]


def _bench(w: float, d: float, h: float) -> list[LocalGeom]:
    return [
        _box(0, 0, h - 0.03, w / 2, d / 2, 0.03),
        _box(-w / 2 + 0.05, 0, (h - 0.06) / 2, 0.03, d / 2, (h - 0.06) / 2),
        _box(w / 2 - 0.05, 0, (h - 0.06) / 2, 0.03, d / 2, (h - 0.06) / 2),
    ]


WALL_MOUNTED: tuple[Category, ...] = (
    Category("picture", (0.4, 1.0), (0.03, 0.04), (0.3, 0.7), (0.9, 0.85, 0.7), 1.0, _picture),
    Category(
        "wall_shelf", (0.6, 1.1), (0.2, 0.28), (0.3, 0.45), (0.5, 0.35, 0.25), 1.0, _wall_shelf
    ),
    Category("switch", (0.08, 0.1), (0.02, 0.03), (0.1, 0.12), (0.95, 0.95, 0.95), 1.0, _switch),
)
STANDING: tuple[Category, ...] = (
    Category("radiator", (0.6, 1.2), (0.08, 0.11), (0.45, 0.6), (0.93, 0.93, 0.93), 1.0, _radiator),
    Category(
        "coat_rack", (0.4, 0.48), (0.4, 0.48), (1.7, 1.9), (0.35, 0.25, 0.15), 1.0, _coat_rack
    ),
    Category("bench", (0.9, 1.4), (0.35, 0.42), (0.42, 0.48), (0.5, 0.35, 0.2), 1.0, _bench),
    Category(
        "hall_cabinet",
        (0.6, 1.0),
        (0.3, 0.4),
        (0.8, 1.1),
        (0.75, 0.72, 0.65),
        1.0,
        CATEGORIES[8].build,
    ),
    Category(
        "plant", (0.4, 0.5), (0.4, 0.5), (0.8, 1.4), (0.2, 0.6, 0.2), 1.0, CATEGORIES[11].build
    ),
)
HALL_CATEGORY_NAMES = tuple(c.name for c in WALL_MOUNTED + STANDING)

# facing direction k (yaw = k * 90 deg) of an object whose back is on a wall with this normal
_K_OF_NORMAL = {(1, 0): 0, (0, 1): 1, (-1, 0): 2, (0, -1): 3}


def along_wall(
    rng: np.random.Generator, cat: Category, segment: SceneObject, at: float, max_w: float
) -> Placed:
    """`cat` with its back on the room face of wall `segment`, `at` (0..1) along it."""
    g = segment.geoms[0]
    k = round(segment.yaw / (math.pi / 2)) % 4
    n = next(v for v, kk in _K_OF_NORMAL.items() if kk == k)
    w, d, h = sample_dims(rng, cat)
    w = min(w, max_w)
    horizontal = n[1] != 0  # the wall runs along x
    lo = (g.pos[0] - g.size[0]) if horizontal else (g.pos[1] - g.size[1])
    length = 2 * (g.size[0] if horizontal else g.size[1])
    s = min(max(lo + at * length, lo + w / 2), lo + length - w / 2)
    face = (g.pos[1] + n[1] * g.size[1]) if horizontal else (g.pos[0] + n[0] * g.size[0])
    off = face + (n[1] if horizontal else n[0]) * (d / 2 + 0.005)
    x, y = (s, off) if horizontal else (off, s)
    return build_object(rng, cat, x, y, k, (w, d, h))


def hall_slots(
    rng: np.random.Generator, segments: list[SceneObject]
) -> list[tuple[SceneObject, float, float]]:
    """(segment, position 0..1, max object width) for every object slot on hall walls."""
    slots = []
    for seg in segments:
        length = 2 * max(seg.geoms[0].size[0], seg.geoms[0].size[1])
        if length < 0.3:
            continue
        k = max(1, math.ceil(length / HALL_SPACING))
        for i in range(k):
            centre = (i + 0.5) / k + float(rng.uniform(-0.1, 0.1)) / k
            slots.append((seg, float(np.clip(centre, 0.0, 1.0)), 0.7 * length / k))
    return slots
