"""Furniture categories built from boxes, cylinders and spheres, and their placement in rooms.

Objects stand against a wall (facing into the room) or free in the room; yaw is a multiple of
90 degrees so footprints stay axis aligned, which keeps occupancy exact.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from services.sim.shapes import Box2, Geom

RGBA = tuple[float, float, float, float]
# Local frame: x across the object (width w), y from back (-d/2) to front (+d/2), z up.
LocalGeom = tuple[str, tuple[float, float, float], tuple[float, float, float]]


@dataclass(frozen=True)
class Category:
    name: str
    width: tuple[float, float]
    depth: tuple[float, float]
    height: tuple[float, float]
    colour: tuple[float, float, float]
    against_wall: float  # probability of standing against a wall
    build: Callable[[float, float, float], list[LocalGeom]]


def _box(cx: float, cy: float, cz: float, hx: float, hy: float, hz: float) -> LocalGeom:
    return ("box", (cx, cy, cz), (hx, hy, hz))


def _cyl(cx: float, cy: float, cz: float, r: float, hz: float) -> LocalGeom:
    return ("cylinder", (cx, cy, cz), (r, hz, 0.0))


def _legs(w: float, d: float, h: float, r: float) -> list[LocalGeom]:
    ox, oy = w / 2 - r - 0.02, d / 2 - r - 0.02
    return [_cyl(sx * ox, sy * oy, h / 2, r, h / 2) for sx in (-1, 1) for sy in (-1, 1)]


def _table(w: float, d: float, h: float) -> list[LocalGeom]:
    return [_box(0, 0, h - 0.02, w / 2, d / 2, 0.02), *_legs(w, d, h - 0.04, 0.03)]


def _chair(w: float, d: float, h: float) -> list[LocalGeom]:
    seat = 0.45
    return [
        _box(0, 0, seat, w / 2, d / 2, 0.025),
        _box(0, -d / 2 + 0.025, (seat + h) / 2, w / 2, 0.025, (h - seat) / 2),
        *_legs(w, d, seat - 0.025, 0.02),
    ]


def _stool(w: float, d: float, h: float) -> list[LocalGeom]:
    return [_cyl(0, 0, h - 0.03, w / 2, 0.03), _cyl(0, 0, (h - 0.06) / 2, 0.04, (h - 0.06) / 2)]


def _bed(w: float, d: float, h: float) -> list[LocalGeom]:
    return [
        _box(0, 0, h * 0.3, w / 2, d / 2, h * 0.3),
        _box(0, -d / 2 + 0.05, h / 2 + 0.2, w / 2, 0.05, h / 2 + 0.2),
        _box(0, -d / 2 + 0.35, h * 0.6 + 0.06, w / 2 - 0.1, 0.2, 0.06),
    ]


def _sofa(w: float, d: float, h: float) -> list[LocalGeom]:
    return [
        _box(0, 0.05, 0.22, w / 2, d / 2 - 0.05, 0.22),
        _box(0, -d / 2 + 0.1, h / 2, w / 2, 0.1, h / 2),
        _box(-w / 2 + 0.1, 0.05, 0.3, 0.1, d / 2 - 0.05, 0.3),
        _box(w / 2 - 0.1, 0.05, 0.3, 0.1, d / 2 - 0.05, 0.3),
    ]


def _solid(w: float, d: float, h: float) -> list[LocalGeom]:
    return [_box(0, 0, h / 2, w / 2, d / 2, h / 2)]


def _shelf(w: float, d: float, h: float) -> list[LocalGeom]:
    boards = [_box(0, 0, z, w / 2, d / 2, 0.015) for z in np.linspace(0.1, h - 0.015, 5)]
    sides = [_box(s * (w / 2 - 0.015), 0, h / 2, 0.015, d / 2, h / 2) for s in (-1, 1)]
    return [_box(0, -d / 2 + 0.01, h / 2, w / 2, 0.01, h / 2), *sides, *boards]


def _desk(w: float, d: float, h: float) -> list[LocalGeom]:
    return [
        _box(0, 0, h - 0.02, w / 2, d / 2, 0.02),
        _box(-w / 2 + 0.2, 0, (h - 0.04) / 2, 0.2, d / 2, (h - 0.04) / 2),
        _box(w / 2 - 0.02, 0, (h - 0.04) / 2, 0.02, d / 2, (h - 0.04) / 2),
    ]


def _tv_stand(w: float, d: float, h: float) -> list[LocalGeom]:
    cab = 0.5
    return [
        _box(0, 0, cab / 2, w / 2, d / 2, cab / 2),
        _box(0, -0.05, cab + (h - cab) / 2, w / 2 - 0.1, 0.03, (h - cab) / 2),
    ]


def _plant(w: float, d: float, h: float) -> list[LocalGeom]:
    pot = 0.35 * h
    return [
        _cyl(0, 0, pot / 2, w / 3, pot / 2),
        ("sphere", (0, 0, pot + (h - pot) / 2), ((h - pot) / 2, 0.0, 0.0)),
    ]


def _lamp(w: float, d: float, h: float) -> list[LocalGeom]:
    return [
        _cyl(0, 0, 0.02, w / 2, 0.02),
        _cyl(0, 0, h / 2, 0.02, h / 2),
        _cyl(0, 0, h - 0.15, w / 2, 0.15),
    ]


def _bin(w: float, d: float, h: float) -> list[LocalGeom]:
    return [_cyl(0, 0, h / 2, w / 2, h / 2)]


CATEGORIES: tuple[Category, ...] = (
    Category("bed", (1.2, 1.8), (1.9, 2.1), (0.5, 0.6), (0.55, 0.35, 0.55), 1.0, _bed),
    Category("sofa", (1.6, 2.2), (0.8, 0.95), (0.8, 0.9), (0.2, 0.35, 0.6), 0.9, _sofa),
    Category("armchair", (0.8, 0.95), (0.8, 0.9), (0.8, 0.95), (0.6, 0.2, 0.2), 0.5, _sofa),
    Category("table", (1.0, 1.6), (0.7, 1.0), (0.72, 0.78), (0.55, 0.4, 0.25), 0.3, _table),
    Category("chair", (0.42, 0.5), (0.42, 0.5), (0.85, 1.0), (0.3, 0.2, 0.1), 0.4, _chair),
    Category("stool", (0.35, 0.45), (0.35, 0.45), (0.45, 0.65), (0.8, 0.6, 0.2), 0.2, _stool),
    Category("desk", (1.1, 1.5), (0.6, 0.75), (0.72, 0.76), (0.85, 0.85, 0.8), 1.0, _desk),
    Category("bookshelf", (0.8, 1.2), (0.3, 0.4), (1.6, 2.0), (0.45, 0.3, 0.2), 1.0, _shelf),
    Category("cabinet", (0.6, 1.0), (0.4, 0.6), (0.8, 1.2), (0.75, 0.75, 0.7), 1.0, _solid),
    Category("fridge", (0.6, 0.75), (0.6, 0.7), (1.7, 1.9), (0.92, 0.92, 0.95), 1.0, _solid),
    Category("tv_stand", (1.2, 1.6), (0.4, 0.5), (1.0, 1.2), (0.1, 0.1, 0.12), 1.0, _tv_stand),
    Category("plant", (0.4, 0.6), (0.4, 0.6), (0.8, 1.5), (0.2, 0.6, 0.2), 0.6, _plant),
    Category("lamp", (0.3, 0.4), (0.3, 0.4), (1.4, 1.7), (0.95, 0.85, 0.5), 0.6, _lamp),
    Category("bin", (0.3, 0.4), (0.3, 0.4), (0.4, 0.6), (0.3, 0.3, 0.3), 0.6, _bin),
)
CATEGORY_NAMES: tuple[str, ...] = tuple(c.name for c in CATEGORIES)
ROOM_WEIGHTS = np.array([0.6, 0.8, 0.8, 1.0, 1.2, 0.8, 0.8, 1.0, 1.0, 0.5, 0.7, 1.2, 0.8, 0.9])
CORRIDOR_CATEGORIES = ("plant", "bin", "lamp", "cabinet", "bookshelf")


@dataclass(frozen=True)
class Placed:
    category: str
    position: tuple[float, float]
    size: tuple[float, float, float]
    yaw: float
    geoms: tuple[Geom, ...]

    def footprint(self) -> Box2:
        x, y = self.position
        return Box2(
            x - self.size[0] / 2, y - self.size[1] / 2, x + self.size[0] / 2, y + self.size[1] / 2
        )


def _to_world(local: list[LocalGeom], k: int, x: float, y: float, rgba: RGBA) -> tuple[Geom, ...]:
    """Rotate local geoms by k*90 degrees (front +y -> yaw) and translate to (x, y)."""
    c, s = round(math.cos(k * math.pi / 2)), round(math.sin(k * math.pi / 2))
    out = []
    for kind, (lx, ly, lz), size in local:
        # local +y (front) maps to direction yaw = k*90deg + 90deg; rotate by (k-1)*90 about z
        wx, wy = c * ly + s * lx, s * ly - c * lx
        hx, hy = (size[0], size[1]) if kind != "box" or k % 2 == 1 else (size[1], size[0])
        out.append(
            Geom(kind, (x + wx, y + wy, lz), (hx, hy, size[2]) if kind == "box" else size, rgba)
        )
    return tuple(out)


def build_object(
    rng: np.random.Generator,
    cat: Category,
    x: float,
    y: float,
    k: int,
    dims: tuple[float, float, float],
) -> Placed:
    """Object of category `cat` centred at (x, y) whose front faces yaw = k*90 degrees."""
    w, d, h = dims
    jitter = rng.uniform(-0.08, 0.08, 3)
    rgba = (*np.clip(np.array(cat.colour) + jitter, 0.0, 1.0).tolist(), 1.0)
    geoms = _to_world(cat.build(w, d, h), k, x, y, rgba)
    size = (d, w, h) if k % 2 == 0 else (w, d, h)
    return Placed(cat.name, (x, y), size, k * math.pi / 2, geoms)


def sample_dims(rng: np.random.Generator, cat: Category) -> tuple[float, float, float]:
    return (
        float(rng.uniform(*cat.width)),
        float(rng.uniform(*cat.depth)),
        float(rng.uniform(*cat.height)),
    )


def candidate_in_room(
    rng: np.random.Generator, cat: Category, room: Box2, margin: float = 0.06
) -> Placed:
    """Random pose for `cat` inside `room`: against one of its walls or free standing."""
    dims = sample_dims(rng, cat)
    w, d, _ = dims
    inner = Box2(
        room.xmin + margin + 0.05,
        room.ymin + margin + 0.05,
        room.xmax - margin - 0.05,
        room.ymax - margin - 0.05,
    )
    if rng.random() < cat.against_wall:
        wall = int(
            rng.integers(4)
        )  # 0: wall at ymin (face +y, k=1), 1: xmax (face -x, k=2), 2: ymax (k=3), 3: xmin (k=0)
        k = (wall + 1) % 4
        if wall in (0, 2):
            x = float(rng.uniform(inner.xmin + w / 2, max(inner.xmin + w / 2, inner.xmax - w / 2)))
            y = inner.ymin + d / 2 if wall == 0 else inner.ymax - d / 2
        else:
            y = float(rng.uniform(inner.ymin + w / 2, max(inner.ymin + w / 2, inner.ymax - w / 2)))
            x = inner.xmax - d / 2 if wall == 1 else inner.xmin + d / 2
    else:
        k = int(rng.integers(4))
        ext = max(w, d) / 2 + 0.6
        x = float(rng.uniform(inner.xmin + ext, max(inner.xmin + ext, inner.xmax - ext)))
        y = float(rng.uniform(inner.ymin + ext, max(inner.ymin + ext, inner.ymax - ext)))
    return build_object(rng, cat, x, y, k, dims)
