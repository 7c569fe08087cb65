"""Seeded apartment floor plans: a corridor with rooms on both sides, doors, dead-end stubs.

Near-symmetric plans (bottom rooms mirror the top ones) appear on purpose: they are the
places where only the intent tells two look-alike branches apart.
"""

from __future__ import annotations

import numpy as np

from services.sim.shapes import Box2, Door, Room

WALL_T = 0.1


def _wall_line(
    axis: str, fixed: float, start: float, end: float, gaps: list[tuple[float, float]]
) -> list[Box2]:
    """Boxes of a wall along `axis` at coordinate `fixed` from start to end, minus door gaps (centre, width)."""
    pieces: list[Box2] = []
    cursor = start
    for centre, width in sorted(gaps):
        lo, hi = centre - width / 2, centre + width / 2
        if lo > cursor:
            pieces.append((cursor, lo))
        cursor = max(cursor, hi)
    if end > cursor:
        pieces.append((cursor, end))
    h = WALL_T / 2
    if axis == "x":
        return [Box2(a - h, fixed - h, b + h, fixed + h) for a, b in pieces if b - a > 1e-6]
    return [Box2(fixed - h, a - h, fixed + h, b + h) for a, b in pieces if b - a > 1e-6]


def _split(rng: np.random.Generator, total: float, n: int, lo: float) -> list[float]:
    """n widths >= lo that sum to total."""
    extra = rng.dirichlet(np.ones(n)) * (total - n * lo)
    return [lo + float(e) for e in extra]


def _door_at(rng: np.random.Generator, a: float, b: float, width: float) -> float:
    margin = 0.3 + width / 2
    return float(rng.uniform(a + margin, b - margin))


def generate_layout(
    rng: np.random.Generator,
) -> tuple[Box2, list[Box2], list[Door], list[Room], bool]:
    """Return (bounds, walls, doors, rooms, symmetric) for one apartment."""
    cw = float(rng.uniform(1.4, 2.0))  # corridor width
    n_top = int(rng.integers(2, 5))
    length = float(n_top * rng.uniform(3.2, 4.3))
    depth_top = float(rng.uniform(3.0, 4.5))
    symmetric = bool(rng.random() < 0.35)
    top_widths = _split(rng, length, n_top, 3.0)
    door_w = [float(rng.uniform(0.9, 1.2)) for _ in range(n_top)]
    if symmetric:
        bot_widths, depth_bot = list(top_widths), depth_top
    else:
        n_bot = int(rng.integers(max(1, n_top - 1), n_top + 2))
        n_bot = max(1, min(n_bot, int(length // 3.0)))
        bot_widths, depth_bot = _split(rng, length, n_bot, 3.0), float(rng.uniform(3.0, 4.5))
    # Dead-end stubs: the corridor runs past the last rooms.
    stub_left = float(rng.uniform(1.5, 3.0)) if rng.random() < 0.5 else 0.0
    stub_right = float(rng.uniform(1.5, 3.0)) if rng.random() < 0.7 else 0.0
    xc0, xc1 = -stub_left, length + stub_right

    rooms: list[Room] = [Room("corridor", Box2(xc0, 0.0, xc1, cw))]
    doors: list[Door] = []
    walls: list[Box2] = []
    gaps_top: list[tuple[float, float]] = []
    gaps_bot: list[tuple[float, float]] = []

    def side(
        widths: list[float],
        y0: float,
        y1: float,
        tag: str,
        gaps: list,
        mirror_doors: list[float] | None,
    ) -> list[float]:
        """Rooms between y0 and y1 along the corridor; returns the door x positions used."""
        xs = np.concatenate([[0.0], np.cumsum(widths)])
        xs[-1] = length
        door_xs: list[float] = []
        for i in range(len(widths)):
            a, b = float(xs[i]), float(xs[i + 1])
            name = f"{tag}{i}"
            rooms.append(Room(name, Box2(a, min(y0, y1), b, max(y0, y1))))
            w = door_w[i % len(door_w)]
            dx = (
                mirror_doors[i] + float(rng.normal(0.0, 0.05))
                if mirror_doors
                else _door_at(rng, a, b, w)
            )
            dx = float(np.clip(dx, a + 0.3 + w / 2, b - 0.3 - w / 2))
            door_xs.append(dx)
            gaps.append((dx, w))
            doors.append(Door((dx, y0), w, "x", ("corridor", name)))
        # walls between neighbouring rooms, sometimes with a connecting door
        lo, hi = min(y0, y1), max(y0, y1)
        for i in range(1, len(widths)):
            x = float(xs[i])
            inner: list[tuple[float, float]] = []
            if rng.random() < 0.3:
                w = 0.9
                dy = _door_at(rng, lo, hi, w)
                inner.append((dy, w))
                doors.append(Door((x, dy), w, "y", (f"{tag}{i - 1}", f"{tag}{i}")))
            walls.extend(_wall_line("y", x, lo, hi, inner))
        walls.extend(_wall_line("y", 0.0, lo, hi, []))
        walls.extend(_wall_line("y", length, lo, hi, []))
        walls.extend(_wall_line("x", y1, 0.0, length, []))
        return door_xs

    top_doors = side(top_widths, cw, cw + depth_top, "top", gaps_top, None)
    side(bot_widths, 0.0, -depth_bot, "bottom", gaps_bot, top_doors if symmetric else None)
    walls.extend(_wall_line("x", cw, xc0, xc1, gaps_top))
    walls.extend(_wall_line("x", 0.0, xc0, xc1, gaps_bot))
    walls.extend(_wall_line("y", xc0, 0.0, cw, []))
    walls.extend(_wall_line("y", xc1, 0.0, cw, []))
    bounds = Box2(xc0 - WALL_T, -depth_bot - WALL_T, xc1 + WALL_T, cw + depth_top + WALL_T)
    return bounds, walls, doors, rooms, symmetric
