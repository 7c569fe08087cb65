"""Scene generator version 2 (templates, HM3D-like instances, textures) and version 1 golden."""

from __future__ import annotations

import hashlib
import json
import math

import cv2
import numpy as np
import pytest
from scipy import ndimage

from services.sim.config import SimServiceConfig
from services.sim.geodesic import Geodesic
from services.sim.mjcf import scene_assets, scene_to_mjcf
from services.sim.occupancy import inflate, occupancy_grid
from services.sim.render import instance_table
from services.sim.scene import ROBOT_RADIUS, generate_scene
from services.sim.scene_v2 import hall_wall_segments
from services.sim.shapes import (
    CEILING_ID,
    DOOR_FRAME_ID,
    FIRST_OBJECT_ID,
    FLOOR_ID,
    NOTHING_ID,
    WALL_ID,
    Scene,
)
from services.sim.sim_config import SimConfig
from services.sim.world import Simulator

# Computed with the generator before version 2 existed: (layout and objects, MJCF text).
V1_GOLDEN = {
    0: ("bf2e46e24c155478", "232dda37e49a26d4"),
    3: ("dc470fa253321483", "9165ad4aa10fdd80"),
    7: ("a392f2dbaf29b9bf", "659d99d8f08ec1f8"),
    23: ("f758cc3765081b30", "ef7c00a05c49a0a7"),
    100000: ("8140a23b1fd48d26", "d9aec4e3ba68a5ad"),
    100007: ("f6d8e428d8b16fc2", "0bca78bac7e92dda"),
}
BUILDING_CATEGORIES = ("wall", "door", "door_frame", "door_lintel", "window")
SIFT_SEEDS = (100000, 100001, 100002)  # straight, T_hall, open_plan
SMALL = SimConfig(width=160, height=120)


def _v1_digest(s: Scene) -> tuple[str, str]:
    objs = [
        [
            o.id,
            o.category,
            list(o.position),
            list(o.size),
            o.yaw,
            [[g.kind, list(g.pos), list(g.size), list(g.rgba)] for g in o.geoms],
        ]
        for o in s.objects
    ]
    layout = [
        [list(b.__dict__.values()) for b in s.walls],
        [[list(d.center), d.width, d.axis, list(d.rooms)] for d in s.doors],
        [[r.name, list(r.bounds.__dict__.values())] for r in s.rooms],
        list(s.bounds.__dict__.values()),
        s.symmetric,
    ]
    return (
        hashlib.sha256(json.dumps([objs, layout]).encode()).hexdigest()[:16],
        hashlib.sha256(scene_to_mjcf(s, SimConfig()).encode()).hexdigest()[:16],
    )


@pytest.fixture(scope="module")
def scenes_0_40() -> list[Scene]:
    return [generate_scene(s, version=2) for s in range(41)]


@pytest.mark.parametrize("seed", sorted(V1_GOLDEN))
def test_version_1_is_unchanged_and_the_default(seed: int) -> None:
    scene = generate_scene(seed)
    assert scene.version == 1 and scene.template == "corridor" and not scene.building
    assert _v1_digest(scene) == V1_GOLDEN[seed]
    assert _v1_digest(generate_scene(seed, version=1)) == V1_GOLDEN[seed]
    assert scene_assets(scene) == {}
    assert scene.structure_ids == tuple(range(FIRST_OBJECT_ID))


def test_version_switch_names_bad_values(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ValueError, match="3"):
        generate_scene(0, version=3)
    with pytest.raises(ValueError, match="scene_version=7"):
        SimConfig(scene_version=7)
    monkeypatch.setenv("IR_SIM_SCENE_VERSION", "1")
    assert SimServiceConfig().scene_version == 1
    monkeypatch.delenv("IR_SIM_SCENE_VERSION")
    assert SimServiceConfig().scene_version == 2  # the HM3D-like scenes unless told


def test_version_2_is_deterministic() -> None:
    a, b = generate_scene(12, version=2), generate_scene(12, version=2)
    assert a.version == 2
    assert scene_to_mjcf(a, SimConfig()) == scene_to_mjcf(b, SimConfig())
    assert scene_assets(a) == scene_assets(b)
    assert scene_to_mjcf(a, SimConfig()) != scene_to_mjcf(
        generate_scene(13, version=2), SimConfig()
    )


def _has_loop(scene: Scene) -> bool:
    """The room graph (rooms, doors and openings) has a cycle: two routes between places."""
    pairs = {frozenset(d.rooms) for d in scene.doors}
    return len(pairs) >= len(scene.rooms)  # a connected graph with E >= V has a cycle


def test_templates_vary_and_one_has_a_loop(scenes_0_40: list[Scene]) -> None:
    templates = {s.template for s in scenes_0_40}
    assert len(templates) >= 4, templates
    assert any(_has_loop(s) for s in scenes_0_40 if s.template == "loop")
    assert any(s.symmetric for s in scenes_0_40)
    areas = [r.bounds.width * r.bounds.height for s in scenes_0_40 for r in s.rooms]
    assert max(areas) / min(areas) > 5  # rooms of very different sizes


def test_instance_ids_unique_categorised_and_structure_only_floor_ceiling(
    scenes_0_40: list[Scene],
) -> None:
    for scene in scenes_0_40[:10]:
        ids = [o.id for o in scene.instances]
        assert len(ids) == len(set(ids)) and min(ids) >= FIRST_OBJECT_ID
        cats = scene.categories
        assert all(cats[i] for i in ids)
        assert scene.structure_ids == (NOTHING_ID, FLOOR_ID, CEILING_ID)
        assert {p.category for p in scene.building} >= {"wall", "door", "door_frame"}
        for wall in (p for p in scene.building if p.category == "wall"):
            assert max(wall.size[0], wall.size[1]) <= 2.5 + 1e-9
        doors = sum(d.kind == "door" for d in scene.doors)
        assert sum(p.category == "door" for p in scene.building) == doors
        assert sum(p.category == "door_frame" for p in scene.building) == 2 * doors


def test_hall_objects_at_least_one_per_2m_of_hall_wall(scenes_0_40: list[Scene]) -> None:
    for scene in scenes_0_40:
        segments = hall_wall_segments(scene)
        wall_len = sum(2 * max(s.geoms[0].size[0], s.geoms[0].size[1]) for _, s in segments)
        halls = [r for r in scene.rooms if r.name in scene.hall_rooms]
        n = sum(any(h.bounds.distance_to(*o.position) == 0.0 for h in halls) for o in scene.objects)
        assert n >= wall_len / 2, (scene.seed, scene.template, n, wall_len)


def test_every_room_reachable_by_the_robot(scenes_0_40: list[Scene]) -> None:
    for scene in scenes_0_40[::3]:
        grid = occupancy_grid(scene, 0.05)
        labels, _ = ndimage.label(~inflate(grid.occupied, ROBOT_RADIUS, grid.resolution))
        first_door = grid.to_cell(np.array([scene.doors[0].center]))[0]
        main = labels == labels[first_door[0], first_door[1]]
        assert labels[first_door[0], first_door[1]] > 0
        for room in scene.rooms:
            b = room.bounds
            i0, j0 = grid.to_cell(np.array([[b.xmin, b.ymin]]))[0]
            i1, j1 = grid.to_cell(np.array([[b.xmax, b.ymax]]))[0]
            assert main[i0 : i1 + 1, j0 : j1 + 1].any(), (scene.seed, room.name)


def _views(part, scene: Scene) -> list[tuple[float, float, float]]:
    """Camera poses 1 m off a building part on both sides, looking at it."""
    if part.category in ("door_frame", "door_lintel"):
        door = min(scene.doors, key=lambda d: math.dist(d.center, part.position))
        normal = (0.0, 1.0) if door.axis == "x" else (1.0, 0.0)
        x, y = door.center
    else:
        normal = (math.cos(part.yaw), math.sin(part.yaw))
        x, y = part.position
    poses = []
    for s in (1.0, -1.0):
        nx, ny = s * normal[0], s * normal[1]
        poses.append((x + nx, y + ny, math.atan2(-ny, -nx)))
    return poses


def test_every_building_instance_shows_in_gt_masks() -> None:
    for seed in (3, 8):
        scene = generate_scene(seed, version=2)
        sim = Simulator(scene, SMALL)
        table = set(instance_table(sim.model).tolist())
        assert {o.id for o in scene.instances} <= table
        seen: set[int] = set()
        for part in scene.building:
            for pose in _views(part, scene):
                for h in (0.4, 1.3):
                    seen |= set(np.unique(sim.render(np.array(pose), camera_height=h).instances))
        missing = [(p.id, p.category) for p in scene.building if p.id not in seen]
        assert not missing, (seed, scene.template, missing)
        assert not seen & {WALL_ID, DOOR_FRAME_ID}  # version 2 has no shared wall / frame ids
        sim.close()


def test_textured_frames_give_100_sift_keypoints() -> None:
    sift = cv2.SIFT_create(contrastThreshold=0.01)
    for seed in SIFT_SEEDS:
        scene = generate_scene(seed, version=2)
        sim, geo = Simulator(scene), Geodesic(scene)
        rng = np.random.default_rng(seed)
        starts = np.nonzero(geo.clearance[geo.free] >= 0.5)[0]
        for _ in range(3):
            x, y = geo.xy_of([int(rng.choice(starts))])[0]
            pose = np.array([x, y, rng.uniform(-math.pi, math.pi)])
            for h in (0.4, 1.3):
                rgb = sim.render(pose, camera_height=h).rgb
                n = len(sift.detect(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), None))
                assert n >= 100, (seed, scene.template, pose, h, n)
        sim.close()
