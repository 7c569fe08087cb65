"""Conventions every package agrees on: instance ids, image and costmap sizes, waypoints,
the training/evaluation seed split and file extensions. One definition each."""

from __future__ import annotations

# Instance ids (int32) of the building itself; every object has its own id >= FIRST_OBJECT_ID.
NOTHING_ID = 0
FLOOR_ID = 1
WALL_ID = 2
CEILING_ID = 3
DOOR_FRAME_ID = 4
FIRST_OBJECT_ID = 10
STRUCTURE_NAMES: dict[int, str] = {
    NOTHING_ID: "nothing",
    FLOOR_ID: "floor",
    WALL_ID: "wall",
    CEILING_ID: "ceiling",
    DOOR_FRAME_ID: "door_frame",
}
# Ids below FIRST_OBJECT_ID are never objects (5..9 are reserved): perception and the map
# builder cull them from the object graph.
STRUCTURE_IDS: tuple[int, ...] = tuple(range(FIRST_OBJECT_ID))
# HM3D-like scenes (simulator scene version 2) annotate walls, doors, frames and windows as
# instances of their own, like HM3D: only floor and ceiling are culled (as ObjectReact does).
HM3D_STRUCTURE_IDS: tuple[int, ...] = (NOTHING_ID, FLOOR_ID, CEILING_ID)

# The costmap is the 240x320 camera image subsampled by 4 (nearest: img[2::4, 2::4]).
IMAGE_SHAPE = (240, 320)  # rows x cols of the default camera
COSTMAP_SHAPE = (60, 80)  # rows x cols

N_WAYPOINTS = 10
WAYPOINT_SPACING = 0.2  # metres between consecutive waypoints

# Scene seeds below this are for development and training; from it on, evaluation only.
EVAL_SEED_START = 100_000

# A mask smaller than this (pixels of the teach image) is no map node: an object becomes
# reachable by the planner only if some teach frame images it this large.
MIN_MASK_PIXELS = 20

MAP_SUFFIX = ".irmap"  # topological map file (shared.mapfile)
TRAVERSAL_SUFFIX = ".npz"  # teach-run traversal file (shared.traversal)


def parse_seeds(spec: str) -> list[int]:
    """'100000-100035' or '0-9,20' (ranges inclusive) -> sorted unique seeds."""
    seeds: set[int] = set()
    for part in spec.split(","):
        part = part.strip()
        if not part:
            continue
        lo, _, hi = part.partition("-")
        try:
            a, b = int(lo), int(hi or lo)
        except ValueError:
            raise ValueError(f"bad seed range {part!r}; use e.g. 100000-100035 or 0-9,20") from None
        if b < a:
            raise ValueError(f"bad seed range {part!r}: end before start")
        if a < 0:
            raise ValueError(f"bad seed range {part!r}: seeds are >= 0")
        seeds.update(range(a, b + 1))
    if not seeds:
        raise ValueError(f"no seeds in {spec!r}")
    return sorted(seeds)


def is_eval_seed(seed: int) -> bool:
    return seed >= EVAL_SEED_START


def training_seeds(spec: str) -> list[int]:
    """`parse_seeds`, refusing evaluation scenes (they are never trained or tuned on)."""
    seeds = parse_seeds(spec)
    bad = [s for s in seeds if is_eval_seed(s)]
    if bad:
        raise ValueError(
            f"seeds {bad[:5]} are evaluation-only (>= {EVAL_SEED_START}); train on 0-{EVAL_SEED_START - 1}"
        )
    return seeds
