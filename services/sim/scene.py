"""Seeded procedural apartments: `generate_scene(seed, version)` and the records it returns.

This module holds version 1 (one corridor, services.sim.layout); version 2 lives in
services.sim.scene_v2 and reuses the furniture placement helpers below.

The same seed always yields the same scene (all randomness flows from one numpy Generator).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from services.sim.furniture import (
    CATEGORIES,
    CORRIDOR_CATEGORIES,
    ROOM_WEIGHTS,
    Placed,
    candidate_in_room,
)
from services.sim.layout import generate_layout
from services.sim.occupancy import ROBOT_TOP, Grid, empty_grid, inflate, occupancy_grid, paint_geom
from services.sim.shapes import (
    FIRST_OBJECT_ID,
    STRUCTURE_IDS,
    Box2,
    Door,
    Geom,
    Room,
    Scene,
    SceneObject,
)
from services.sim.sim_config import SCENE_VERSIONS

__all__ = [
    "STRUCTURE_IDS",
    "Scene",
    "SceneObject",
    "Geom",
    "Door",
    "Room",
    "Box2",
    "generate_scene",
    "SCENE_VERSIONS",
    "DEFAULT_SCENE_VERSION",
]

MIN_OBJECTS, MAX_OBJECTS = 20, 60
CHECK_RES = 0.1  # coarse grid for the "furniture must not cut the flat in two" check
ROBOT_RADIUS = 0.18
DOOR_KEEPOUT = 0.75  # metres of free floor kept in front of every door


def _connected(occupied: np.ndarray, doors: list[Door], grid: Grid) -> bool:
    """One free region holds every door (so all rooms stay reachable)."""
    free = ~inflate(occupied, ROBOT_RADIUS, grid.resolution)
    labels, _ = ndimage.label(free)
    door_cells = grid.to_cell(np.array([d.center for d in doors]))
    door_labels = labels[door_cells[:, 0], door_cells[:, 1]]
    return bool(np.all(door_labels > 0) and np.all(door_labels == door_labels[0]))


def _clear_of_doors(p: Placed, doors: list[Door]) -> bool:
    fp = p.footprint()
    return all(fp.distance_to(*d.center) > d.width / 2 + DOOR_KEEPOUT for d in doors)


def furniture_plan(rng: np.random.Generator, rooms: list[Room]) -> list[tuple[Room, int]]:
    """(room, category index) to try, about one object per 3.2 m^2 and >= 3 per room."""
    weights = ROOM_WEIGHTS / ROOM_WEIGHTS.sum()
    target = int(
        np.clip(
            sum(r.bounds.width * r.bounds.height for r in rooms) / 3.2, MIN_OBJECTS, MAX_OBJECTS
        )
    )
    plan: list[tuple[Room, int]] = []
    for room in rooms:
        plan += [
            (room, int(rng.choice(len(CATEGORIES), p=weights)))
            for _ in range(
                max(
                    3,
                    round(
                        target
                        * room.bounds.width
                        * room.bounds.height
                        / sum(r.bounds.width * r.bounds.height for r in rooms)
                    ),
                )
            )
        ]
    return plan


def fits(
    cand: Placed,
    room: Room,
    scene: Scene,
    grid: Grid,
    placed: list[Placed],
    hall: bool,
    blockers: tuple[Box2, ...] = (),
) -> bool:
    """Inside `room`, clear of doors, `placed` and `blockers`, narrow in a hall, and leaves
    every door reachable; on success `grid` gains the candidate."""
    fp = cand.footprint()
    inside = (
        fp.xmin >= room.bounds.xmin
        and fp.xmax <= room.bounds.xmax
        and fp.ymin >= room.bounds.ymin
        and fp.ymax <= room.bounds.ymax
    )
    if (
        not inside
        or not _clear_of_doors(cand, scene.doors)
        or any(fp.overlaps(p.footprint(), 0.1) for p in placed)
        or any(fp.overlaps(b, 0.05) for b in blockers)
    ):
        return False
    if hall and min(fp.width, fp.height) > 0.5:
        return False  # keep the corridor passable
    trial = grid.occupied.copy()
    trial_grid = Grid(trial, grid.origin, grid.resolution)
    for g in cand.geoms:
        paint_geom(trial_grid, g, ROBOT_TOP)
    if not _connected(trial, scene.doors, grid):
        return False
    grid.occupied[:] = trial
    return True


def place_plan(
    rng: np.random.Generator,
    plan: list[tuple[Room, int]],
    scene: Scene,
    grid: Grid,
    placed: list[Placed],
    blockers: tuple[Box2, ...] = (),
) -> None:
    """Try each (room, category) of `plan` up to 6 times; append what fits to `placed`."""
    for room, cat_index in plan:
        if len(placed) >= MAX_OBJECTS:
            break
        for _attempt in range(6):
            cand = candidate_in_room(rng, CATEGORIES[cat_index], room.bounds)
            if fits(cand, room, scene, grid, placed, room.name in scene.hall_rooms, blockers):
                placed.append(cand)
                break


def _place_furniture(rng: np.random.Generator, scene: Scene) -> list[Placed]:
    grid = empty_grid(scene.bounds, CHECK_RES)
    skeleton = occupancy_grid(scene, CHECK_RES)
    grid.occupied[:] = skeleton.occupied
    placed: list[Placed] = []
    rooms = [r for r in scene.rooms if r.name != "corridor"]
    corridor = next(r for r in scene.rooms if r.name == "corridor")
    plan = furniture_plan(rng, rooms)
    corridor_cats = [i for i, c in enumerate(CATEGORIES) if c.name in CORRIDOR_CATEGORIES]
    plan += [(corridor, int(rng.choice(corridor_cats))) for _ in range(int(rng.integers(1, 4)))]
    place_plan(rng, plan, scene, grid, placed)
    return placed


DEFAULT_SCENE_VERSION = 1  # the committed benchmark and the shipped weights use version 1


def generate_scene(seed: int, version: int = DEFAULT_SCENE_VERSION) -> Scene:
    """Procedural apartment for `seed`.

    version 1: corridor, >= 3 rooms, doors, dead ends, 20-60 objects, shared structure ids;
    version 2: one of several templates, HM3D-like instances, textures (services.sim.scene_v2).
    """
    if version not in SCENE_VERSIONS:
        raise ValueError(f"scene version {version!r} unknown; choose one of {SCENE_VERSIONS}")
    if version == 2:
        from services.sim.scene_v2 import generate_scene_v2

        return generate_scene_v2(seed)
    if seed < 0:
        raise ValueError(f"scene seed must be >= 0, got {seed}")
    rng = np.random.default_rng(seed)
    for _ in range(20):
        bounds, walls, doors, rooms, symmetric = generate_layout(rng)
        scene = Scene(
            seed=seed, bounds=bounds, walls=walls, doors=doors, rooms=rooms, symmetric=symmetric
        )
        placed = _place_furniture(rng, scene)
        if len(placed) >= MIN_OBJECTS:
            break
    else:
        raise RuntimeError(
            f"scene seed {seed}: could not place {MIN_OBJECTS} objects in 20 layouts; report this seed"
        )
    scene.objects = [
        SceneObject(FIRST_OBJECT_ID + i, p.category, p.position, p.size, p.yaw, p.geoms)
        for i, p in enumerate(placed)
    ]
    return scene
