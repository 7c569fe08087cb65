"""Version 2 procedural apartments: several templates, HM3D-like instances, textures.

`generate_scene_v2(seed)` draws everything from one numpy Generator seeded by `seed`: the plan
(services.sim.layouts_v2), the building instances (services.sim.hm3d), room furniture as in
version 1, and hall objects along every hall wall (services.sim.hall_objects). Objects are
numbered from FIRST_OBJECT_ID as in version 1, building instances after them; the texture each
geom wears follows from its instance id (services.sim.textures).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from services.sim.furniture import Placed
from services.sim.hall_objects import STANDING, WALL_MOUNTED, along_wall, hall_slots
from services.sim.hm3d import building
from services.sim.layouts_v2 import EDGE_EPS, generate_plan
from services.sim.occupancy import empty_grid, occupancy_grid
from services.sim.scene import MIN_OBJECTS, fits, furniture_plan, place_plan
from services.sim.shapes import FIRST_OBJECT_ID, Box2, Door, Room, Scene, SceneObject
from services.sim.textures import BANK_PREFIX, UNIQUE_PREFIX, bank_index

VERSION = 2
CHECK_RES = 0.1
WALL_HEIGHT, DOOR_HEIGHT = 2.5, 2.05
SWITCH = next(c for c in WALL_MOUNTED if c.name == "switch")
P_STANDING = 0.45  # share of hall slots that first try a floor-standing object
MOUNTED_WEIGHTS = np.array([0.6, 0.25, 0.15])  # picture, wall shelf, switch


def _within(inner: Box2, outer: Box2) -> bool:
    return (
        inner.xmin >= outer.xmin - EDGE_EPS
        and inner.xmax <= outer.xmax + EDGE_EPS
        and inner.ymin >= outer.ymin - EDGE_EPS
        and inner.ymax <= outer.ymax + EDGE_EPS
    )


def hall_wall_segments(scene: Scene) -> list[tuple[Room, SceneObject]]:
    """(hall room, wall segment on its side) for every wall segment of a corridor or hall."""
    halls = [r for r in scene.rooms if r.name in scene.hall_rooms]
    out = []
    for part in scene.building:
        if part.category != "wall":
            continue
        fp = part.geoms[0].footprint()
        out += [(h, part) for h in halls if _within(fp, h.bounds)]
    return out


def _gap_box(door: Door) -> Box2:
    """The doorway itself, 0.1 m wider each side, 0.3 m deep into both rooms."""
    x, y = door.center
    a, c = door.width / 2 + 0.1, 0.3
    return (
        Box2(x - a, y - c, x + a, y + c) if door.axis == "x" else Box2(x - c, y - a, x + c, y + a)
    )


def _mounted_fits(
    cand: Placed, room: Room, scene: Scene, placed: list[Placed], blockers: tuple[Box2, ...]
) -> bool:
    """A wall-mounted object hangs above the robot: it only has to miss doors and neighbours."""
    fp = cand.footprint()
    return (
        _within(fp, room.bounds)
        and not any(fp.overlaps(_gap_box(d), 0.0) for d in scene.doors)
        and not any(fp.overlaps(p.footprint(), 0.02) for p in placed)
        and not any(fp.overlaps(b, 0.05) for b in blockers)
    )


def _place_hall_objects(
    rng: np.random.Generator, scene: Scene, grid, placed: list[Placed], blockers: tuple[Box2, ...]
) -> None:
    """About one object per HALL_SPACING metres of hall wall: floor-standing where it fits,
    else a wall-mounted one."""
    segments = hall_wall_segments(scene)
    room_of = {id(seg): room for room, seg in segments}
    mounted_p = MOUNTED_WEIGHTS / MOUNTED_WEIGHTS.sum()
    for seg, at, max_w in hall_slots(rng, [s for _, s in segments]):
        room = room_of[id(seg)]
        if rng.random() < P_STANDING:
            cat = STANDING[int(rng.integers(len(STANDING)))]
            cand = along_wall(rng, cat, seg, at, max_w)
            if fits(cand, room, scene, grid, placed, True, blockers):
                placed.append(cand)
                continue
        # a wall-mounted object, then a light switch (small enough for what is left)
        for cat in (WALL_MOUNTED[int(rng.choice(len(WALL_MOUNTED), p=mounted_p))], SWITCH):
            cand = along_wall(rng, cat, seg, at, max_w)
            if _mounted_fits(cand, room, scene, placed, blockers):
                placed.append(cand)
                break


def _dress(seed: int, obj: SceneObject, new_id: int) -> SceneObject:
    """The instance renumbered, its geoms wearing the texture its id selects."""
    if obj.category == "wall":
        material = f"m_{UNIQUE_PREFIX}{new_id}"
    else:
        material = f"m_{BANK_PREFIX}{bank_index(seed, new_id)}"
    geoms = tuple(dataclasses.replace(g, material=material) for g in obj.geoms)
    return dataclasses.replace(obj, id=new_id, geoms=geoms)


def generate_scene_v2(seed: int) -> Scene:
    """Version 2 apartment for `seed` (template, building instances, furniture, hall objects)."""
    if seed < 0:
        raise ValueError(f"scene seed must be >= 0, got {seed}")
    rng = np.random.default_rng(seed)
    for _ in range(20):
        plan = generate_plan(rng)
        parts, walls = building(rng, plan, WALL_HEIGHT, DOOR_HEIGHT)
        boxes = [r.bounds for r in plan.rooms]
        bounds = Box2(
            min(b.xmin for b in boxes) - 0.1,
            min(b.ymin for b in boxes) - 0.1,
            max(b.xmax for b in boxes) + 0.1,
            max(b.ymax for b in boxes) + 0.1,
        )
        scene = Scene(
            seed=seed,
            bounds=bounds,
            walls=walls,
            doors=plan.doors,
            rooms=plan.rooms,
            symmetric=plan.symmetric,
            wall_height=WALL_HEIGHT,
            door_height=DOOR_HEIGHT,
            version=VERSION,
            template=plan.template,
            building=parts,
            hall_rooms=plan.halls,
        )
        grid = empty_grid(scene.bounds, CHECK_RES)
        grid.occupied[:] = occupancy_grid(scene, CHECK_RES).occupied
        blockers = tuple(p.geoms[0].footprint() for p in parts if p.category == "door")
        placed: list[Placed] = []
        rooms = [r for r in plan.rooms if r.name not in plan.halls]
        place_plan(rng, furniture_plan(rng, rooms), scene, grid, placed, blockers)
        _place_hall_objects(rng, scene, grid, placed, blockers)
        if len(placed) >= MIN_OBJECTS:
            break
    else:
        raise RuntimeError(
            f"scene seed {seed} (version 2): could not place {MIN_OBJECTS} objects in 20 layouts; report this seed"
        )
    objects = [
        SceneObject(FIRST_OBJECT_ID + i, p.category, p.position, p.size, p.yaw, p.geoms)
        for i, p in enumerate(placed)
    ]
    first_part = FIRST_OBJECT_ID + len(objects)
    scene.objects = [_dress(seed, o, o.id) for o in objects]
    scene.building = [_dress(seed, p, first_part + i) for i, p in enumerate(parts)]
    return scene
