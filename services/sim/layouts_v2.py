"""Version 2 floor plans: several templates of rooms (rectangles) joined by doors and openings.

Templates: "straight" (the version 1 corridor with dead-end stubs and mirrored sides), "L_hall",
"T_hall" (optionally mirrored wings), "open_plan" (living room open to a kitchen, entry hall)
and "loop" (a ring corridor round a core of rooms: two routes between most places). Rooms are
axis-aligned rectangles whose edges lie on wall centre lines; walls are derived from them (see
services.sim.hm3d), so a template only says where rooms are and which pairs connect.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.sim.layout import generate_layout
from services.sim.shapes import Box2, Door, Room

TEMPLATES = ("straight", "L_hall", "T_hall", "open_plan", "loop")
EDGE_EPS = 1e-6
DOOR_MARGIN = 0.35  # metres of wall kept between a door gap and the end of the shared edge


@dataclass
class Plan:
    """One floor plan: rooms, doors (kind door or opening), and which rooms are halls."""

    template: str
    rooms: list[Room]
    doors: list[Door]
    halls: tuple[str, ...]
    symmetric: bool = False

    def room(self, name: str) -> Room:
        for r in self.rooms:
            if r.name == name:
                return r
        raise KeyError(f"plan {self.template} has no room {name!r}")


def shared_edge(a: Box2, b: Box2) -> tuple[str, float, float, float] | None:
    """(axis, fixed, lo, hi) of the wall two touching rectangles share, or None.

    axis "x": the wall runs along x at y = fixed, spanning lo..hi; "y" likewise."""
    for fa, fb, axis in ((a.ymax, b.ymin, "x"), (a.ymin, b.ymax, "x")):
        if abs(fa - fb) < EDGE_EPS:
            lo, hi = max(a.xmin, b.xmin), min(a.xmax, b.xmax)
            if hi - lo > EDGE_EPS:
                return axis, fa, lo, hi
    for fa, fb in ((a.xmax, b.xmin), (a.xmin, b.xmax)):
        if abs(fa - fb) < EDGE_EPS:
            lo, hi = max(a.ymin, b.ymin), min(a.ymax, b.ymax)
            if hi - lo > EDGE_EPS:
                return "y", fa, lo, hi
    return None


def connect(
    rng: np.random.Generator,
    a: Room,
    b: Room,
    width: float,
    kind: str = "door",
    margin: float = DOOR_MARGIN,
) -> Door | None:
    """A door (or opening) of `width` at a random place on the wall a and b share; None when
    they share no wall long enough."""
    edge = shared_edge(a.bounds, b.bounds)
    if edge is None:
        return None
    axis, fixed, lo, hi = edge
    margin = margin if kind == "door" else 0.0
    if hi - lo < width + 2 * margin - EDGE_EPS:
        return None
    c = float(
        rng.uniform(lo + margin + width / 2, max(lo + margin + width / 2, hi - margin - width / 2))
    )
    centre = (c, fixed) if axis == "x" else (fixed, c)
    return Door(centre, width, axis, (a.name, b.name), kind)


def opening_between(a: Room, b: Room) -> Door:
    """An opening over the whole wall two hall pieces share (they read as one hall)."""
    edge = shared_edge(a.bounds, b.bounds)
    if edge is None:
        raise ValueError(f"rooms {a.name} and {b.name} do not touch: {a.bounds} {b.bounds}")
    axis, fixed, lo, hi = edge
    c = (lo + hi) / 2
    return Door(
        (c, fixed) if axis == "x" else (fixed, c), hi - lo, axis, (a.name, b.name), "opening"
    )


def _door_width(rng: np.random.Generator) -> float:
    return float(rng.uniform(0.9, 1.1))


def split(rng: np.random.Generator, total: float, n: int, lo: float) -> list[float]:
    """n widths >= lo summing to total, of deliberately uneven sizes."""
    extra = rng.dirichlet(np.full(n, 0.7)) * (total - n * lo)
    return [lo + float(e) for e in extra]


def row(
    hall: Room,
    side: str,
    span: tuple[float, float],
    depth: float,
    widths: list[float],
    tag: str,
) -> list[Room]:
    """Rooms side by side on `side` ("n", "s", "e", "w") of `hall`, along `span` of that side."""
    rooms = []
    edges = np.concatenate([[span[0]], span[0] + np.cumsum(widths)])
    edges[-1] = span[1]
    b = hall.bounds
    for i in range(len(widths)):
        a, z = float(edges[i]), float(edges[i + 1])
        box = {
            "n": Box2(a, b.ymax, z, b.ymax + depth),
            "s": Box2(a, b.ymin - depth, z, b.ymin),
            "e": Box2(b.xmax, a, b.xmax + depth, z),
            "w": Box2(b.xmin - depth, a, b.xmin, z),
        }[side]
        rooms.append(Room(f"{tag}{i}", box))
    return rooms


def _count(rng: np.random.Generator, length: float, min_w: float, most: int) -> int:
    return max(1, min(most, int(rng.integers(1, max(2, int(length // min_w) + 1)))))


def _row_rooms(
    rng: np.random.Generator,
    hall: Room,
    side: str,
    span: tuple[float, float],
    depth: float,
    tag: str,
) -> list[Room]:
    length = span[1] - span[0]
    n = _count(rng, length, 2.4, 4)
    return row(hall, side, span, depth, split(rng, length, n, min(2.2, length / n)), tag)


def _link(rng: np.random.Generator, plan: Plan, p_extra: float = 0.3) -> None:
    """Doors: each non-hall room to a hall it touches, doors between touching rooms with
    probability p_extra (rooms that open into each other), then doors that let every stranded
    room in through a reached neighbour. Raises LayoutError when some room stays cut off."""
    halls = [plan.room(h) for h in plan.halls]
    linked = {frozenset(d.rooms) for d in plan.doors}

    def add(door: Door | None) -> None:
        if door is not None:
            plan.doors.append(door)
            linked.add(frozenset(door.rooms))

    for room in plan.rooms:
        if room.name not in plan.halls and not any(room.name in pair for pair in linked):
            touching = [h for h in halls if shared_edge(h.bounds, room.bounds) is not None]
            for hall in touching[:1]:
                add(connect(rng, hall, room, _door_width(rng)))
    pairs = [
        (a, b)
        for i, a in enumerate(plan.rooms)
        for b in plan.rooms[i + 1 :]
        if not (a.name in plan.halls and b.name in plan.halls)
    ]
    for a, b in pairs:
        if rng.random() < p_extra and frozenset((a.name, b.name)) not in linked:
            add(connect(rng, a, b, _door_width(rng)))
    for _ in range(len(plan.rooms)):
        reached = _reached(plan)
        stranded = [r for r in plan.rooms if r.name not in reached]
        if not stranded:
            return
        for a, b in pairs:
            if (a.name in reached) != (b.name in reached):
                add(connect(rng, a, b, _door_width(rng)))
    stranded_names = [r.name for r in plan.rooms if r.name not in _reached(plan)]
    if stranded_names:
        raise LayoutError(f"template {plan.template}: rooms {stranded_names} have no way in")


class LayoutError(RuntimeError):
    pass


def _reached(plan: Plan) -> set[str]:
    """Rooms connected to the first hall through doors and openings."""
    seen, todo = {plan.halls[0]}, [plan.halls[0]]
    while todo:
        cur = todo.pop()
        for d in plan.doors:
            if cur in d.rooms:
                other = d.rooms[1] if d.rooms[0] == cur else d.rooms[0]
                if other not in seen:
                    seen.add(other)
                    todo.append(other)
    return seen


def straight(rng: np.random.Generator) -> Plan:
    """The version 1 plan (corridor, stubs, mirrored sides); its walls are rebuilt from rooms."""
    _, _, doors, rooms, symmetric = generate_layout(rng)
    return Plan("straight", rooms, doors, ("corridor",), symmetric)


def l_hall(rng: np.random.Generator) -> Plan:
    c = float(rng.uniform(1.3, 1.8))
    lx, ly = float(rng.uniform(7.0, 12.0)), float(rng.uniform(5.0, 9.0))
    stub = float(rng.uniform(1.5, 3.0)) if rng.random() < 0.5 else 0.0
    a = Room("hall", Box2(-stub, 0.0, lx, c))
    b = Room("hall_b", Box2(lx - c, c, lx, c + ly))
    dn = float(rng.uniform(2.4, min(4.5, ly - 0.1)))
    rooms = [a, b]
    rooms += _row_rooms(rng, a, "n", (0.0, lx - c), dn, "north")
    rooms += _row_rooms(rng, a, "s", (0.0, lx), float(rng.uniform(2.2, 4.5)), "south")
    rooms += _row_rooms(rng, b, "e", (c, c + ly), float(rng.uniform(2.2, 4.0)), "east")
    if ly - dn >= 2.2:
        rooms += _row_rooms(rng, b, "w", (c + dn, c + ly), float(rng.uniform(2.2, 4.0)), "west")
    plan = Plan("L_hall", rooms, [opening_between(a, b)], ("hall", "hall_b"))
    _link(rng, plan)
    return plan


def t_hall(rng: np.random.Generator) -> Plan:
    c = float(rng.uniform(1.3, 1.8))
    length = float(rng.uniform(9.0, 14.0))
    lb = float(rng.uniform(3.5, 6.0))
    symmetric = bool(rng.random() < 0.4)
    xm = length / 2 if symmetric else float(rng.uniform(0.35, 0.65) * length)
    stubs = [float(rng.uniform(1.5, 2.5)) if rng.random() < 0.5 else 0.0 for _ in range(2)]
    if symmetric:
        stubs[1] = stubs[0]
    main = Room("hall", Box2(-stubs[0], 0.0, length + stubs[1], c))
    branch = Room("hall_b", Box2(xm - c / 2, -lb, xm + c / 2, 0.0))
    rooms = [main, branch]
    rooms += _row_rooms(rng, main, "n", (0.0, length), float(rng.uniform(2.4, 4.5)), "north")
    west = _row_rooms(rng, main, "s", (0.0, xm - c / 2), lb, "sw")
    if symmetric:  # the east wing mirrors the west one about the branch axis
        east = [
            Room(
                f"se{i}",
                Box2(2 * xm - r.bounds.xmax, r.bounds.ymin, 2 * xm - r.bounds.xmin, r.bounds.ymax),
            )
            for i, r in enumerate(west)
        ]
    else:
        east = _row_rooms(rng, main, "s", (xm + c / 2, length), lb, "se")
    rooms += west + east
    half = c / 2 + float(rng.uniform(1.0, 2.4))
    end = Room("end", Box2(xm - half, -lb - float(rng.uniform(2.2, 3.5)), xm + half, -lb))
    rooms.append(end)
    # the branch's dead end is only a hall width wide: a door with a narrower margin fits there
    doors = [opening_between(main, branch), connect(rng, branch, end, 0.9, margin=0.2)]
    plan = Plan("T_hall", rooms, [d for d in doors if d is not None], ("hall", "hall_b"), symmetric)
    _link(rng, plan)
    return plan


def open_plan(rng: np.random.Generator) -> Plan:
    wl, hl = float(rng.uniform(5.0, 7.5)), float(rng.uniform(4.5, 6.2))
    wk, hk = float(rng.uniform(2.5, 3.5)), float(rng.uniform(2.4, hl - 1.9))
    c = float(rng.uniform(1.3, 1.7))
    living = Room("living", Box2(0.0, 0.0, wl, hl))
    kitchen = Room("kitchen", Box2(wl, 0.0, wl + wk, hk))
    bath = Room("bath", Box2(wl, hk, wl + wk, hl))
    hall = Room("hall", Box2(-c, 0.0, 0.0, hl))
    rooms = [hall, living, kitchen, bath]
    rooms += _row_rooms(rng, living, "n", (-c, wl + wk), float(rng.uniform(2.6, 4.2)), "north")
    rooms += _row_rooms(rng, hall, "w", (0.0, hl), float(rng.uniform(2.2, 3.5)), "west")
    doors = [
        connect(rng, living, kitchen, float(rng.uniform(1.6, min(2.6, hk - 0.4))), "opening"),
        connect(rng, hall, living, float(rng.uniform(1.4, 2.4)), "opening"),
    ]
    plan = Plan("open_plan", rooms, [d for d in doors if d is not None], ("hall",))
    if len(plan.doors) != 2:
        raise LayoutError(
            f"open_plan: living {wl:.2f}x{hl:.2f}, kitchen height {hk:.2f}: no opening fits"
        )
    _link(rng, plan, p_extra=0.35)
    return plan


def loop(rng: np.random.Generator) -> Plan:
    c = float(rng.uniform(1.3, 1.7))
    w, h = float(rng.uniform(8.0, 12.5)), float(rng.uniform(3.2, 4.5)) + 2 * c
    ring = [
        Room("hall", Box2(0.0, 0.0, w, c)),
        Room("hall_n", Box2(0.0, h - c, w, h)),
        Room("hall_w", Box2(0.0, c, c, h - c)),
        Room("hall_e", Box2(w - c, c, w, h - c)),
    ]
    south, north, west, east = ring
    # the core between the hall pieces, split across x; hall's north side is its south wall
    n_core = _count(rng, w - 2 * c, 2.6, 3)
    widths = split(rng, w - 2 * c, n_core, min(2.2, (w - 2 * c) / n_core))
    cores = row(south, "n", (c, w - c), h - 2 * c, widths, "core")
    rooms = [*ring, *cores]
    rooms += _row_rooms(rng, south, "s", (0.0, w), float(rng.uniform(2.2, 4.5)), "south")
    rooms += _row_rooms(rng, north, "n", (0.0, w), float(rng.uniform(2.2, 4.5)), "north")
    doors = [opening_between(a, b) for a in (west, east) for b in (south, north)]
    plan = Plan("loop", rooms, doors, ("hall", "hall_n", "hall_w", "hall_e"))
    through = cores[int(rng.integers(len(cores)))]
    for hall in (south, north):  # one core room opens to both halls: a route through it
        door = connect(rng, hall, through, _door_width(rng))
        if door is not None:
            plan.doors.append(door)
    _link(rng, plan)
    return plan


BUILDERS = {
    "straight": straight,
    "L_hall": l_hall,
    "T_hall": t_hall,
    "open_plan": open_plan,
    "loop": loop,
}


def generate_plan(rng: np.random.Generator) -> Plan:
    """A plan of a random template (retrying the template's own draws when one does not fit)."""
    template = TEMPLATES[int(rng.integers(len(TEMPLATES)))]
    for _ in range(10):
        try:
            return BUILDERS[template](rng)
        except LayoutError:
            continue
    raise LayoutError(f"template {template}: no plan fitted in 10 tries")
