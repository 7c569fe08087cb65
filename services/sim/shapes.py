"""Plain geometry records a procedural scene is made of (no MuJoCo, no numpy state)."""

from __future__ import annotations

from dataclasses import dataclass, field

# Version 1 scenes paint walls, door frames and so on with the shared structure ids; version 2
# scenes (HM3D-like) give every wall segment, door leaf and frame side its own id >=
# FIRST_OBJECT_ID and keep only nothing, floor and ceiling shared (shared/conventions.py).
from shared.conventions import (  # noqa: F401  (re-exported for the scene's users)
    CEILING_ID,
    DOOR_FRAME_ID,
    FIRST_OBJECT_ID,
    FLOOR_ID,
    NOTHING_ID,
    STRUCTURE_IDS,
    STRUCTURE_NAMES,
    WALL_ID,
)
from shared.conventions import HM3D_STRUCTURE_IDS as V2_STRUCTURE_IDS
from shared.conventions import STRUCTURE_IDS as V1_STRUCTURE_IDS


@dataclass(frozen=True)
class Box2:
    """Axis-aligned rectangle in world metres."""

    xmin: float
    ymin: float
    xmax: float
    ymax: float

    @property
    def center(self) -> tuple[float, float]:
        return (0.5 * (self.xmin + self.xmax), 0.5 * (self.ymin + self.ymax))

    @property
    def width(self) -> float:
        return self.xmax - self.xmin

    @property
    def height(self) -> float:
        return self.ymax - self.ymin

    def overlaps(self, other: Box2, margin: float = 0.0) -> bool:
        return not (
            self.xmax + margin <= other.xmin
            or other.xmax + margin <= self.xmin
            or self.ymax + margin <= other.ymin
            or other.ymax + margin <= self.ymin
        )

    def distance_to(self, x: float, y: float) -> float:
        dx = max(self.xmin - x, 0.0, x - self.xmax)
        dy = max(self.ymin - y, 0.0, y - self.ymax)
        return (dx * dx + dy * dy) ** 0.5


@dataclass(frozen=True)
class Geom:
    """One primitive in world coordinates, axis aligned.

    size: box -> half extents (hx, hy, hz); cylinder -> (radius, half height, 0);
    sphere -> (radius, 0, 0). material: MJCF material name ("" = flat colour, version 1).
    """

    kind: str
    pos: tuple[float, float, float]
    size: tuple[float, float, float]
    rgba: tuple[float, float, float, float]
    material: str = ""

    @property
    def zmin(self) -> float:
        return self.pos[2] - (
            self.size[0]
            if self.kind == "sphere"
            else self.size[2]
            if self.kind == "box"
            else self.size[1]
        )

    def footprint(self) -> Box2:
        """Bounding rectangle on the floor plane (exact for boxes)."""
        if self.kind == "box":
            hx, hy = self.size[0], self.size[1]
        else:
            hx = hy = self.size[0]
        return Box2(self.pos[0] - hx, self.pos[1] - hy, self.pos[0] + hx, self.pos[1] + hy)


@dataclass(frozen=True)
class SceneObject:
    """A furniture object: one instance id, several primitives."""

    id: int
    category: str
    position: tuple[float, float]
    size: tuple[float, float, float]  # full extents along world x, y, z
    yaw: float  # direction the object's front faces, radians
    geoms: tuple[Geom, ...]

    def footprint(self) -> Box2:
        x, y = self.position
        return Box2(
            x - self.size[0] / 2, y - self.size[1] / 2, x + self.size[0] / 2, y + self.size[1] / 2
        )


@dataclass(frozen=True)
class Door:
    """An opening in a wall. axis 'x': the wall runs along x (opening spans x); 'y' likewise.

    kind "door": a doorway (frame, lintel, open leaf in version 2); "opening": a wide gap with
    nothing around it (open-plan rooms, joints between hall pieces; version 2 only).
    """

    center: tuple[float, float]
    width: float
    axis: str
    rooms: tuple[str, str]
    kind: str = "door"


@dataclass(frozen=True)
class Room:
    name: str
    bounds: Box2


@dataclass
class Scene:
    """A procedural apartment. Walls are full-height boxes; doors are gaps with a lintel.

    `walls` is what blocks the robot (occupancy); version 1 also renders them as shared-id
    geoms. Version 2 renders `building` instead: wall segments, door leaves, frame sides and
    windows, each its own instance, whose wall footprints are exactly `walls`.
    """

    seed: int
    bounds: Box2
    walls: list[Box2]
    doors: list[Door]
    rooms: list[Room]
    objects: list[SceneObject] = field(default_factory=list)
    wall_height: float = 2.5
    door_height: float = 2.05
    wall_thickness: float = 0.1
    symmetric: bool = False
    version: int = 1
    template: str = "corridor"
    building: list[SceneObject] = field(default_factory=list)
    hall_rooms: tuple[str, ...] = ("corridor",)  # rooms that are corridors or halls

    @property
    def structure_ids(self) -> tuple[int, ...]:
        """Instance ids that are the building, not objects (a map culls them from its graph)."""
        return V1_STRUCTURE_IDS if self.version == 1 else V2_STRUCTURE_IDS

    @property
    def instances(self) -> list[SceneObject]:
        """Every instance with its own id: building parts then objects."""
        return [*self.building, *self.objects]

    @property
    def categories(self) -> dict[int, str]:
        """Instance id -> category name for every id a GT instance mask of this scene can hold."""
        named = {i: STRUCTURE_NAMES.get(i, "reserved") for i in self.structure_ids}
        return named | {o.id: o.category for o in self.instances}

    def object_by_id(self, object_id: int) -> SceneObject:
        for obj in self.objects:
            if obj.id == object_id:
                return obj
        raise KeyError(
            f"scene {self.seed} has no object id {object_id}; ids are {[o.id for o in self.objects]}"
        )
