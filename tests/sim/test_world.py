"""Camera exactness (depth to 1 mm, instance ids), contact, determinism, traversal files."""

import hashlib

import numpy as np
import pytest

from services.sim.scene import generate_scene
from services.sim.shapes import CEILING_ID, FLOOR_ID, WALL_ID, Box2, Geom, Room, Scene, SceneObject
from services.sim.sim_config import SimConfig
from services.sim.traversal import render_traversal
from services.sim.world import Simulator
from shared.traversal import TraversalError, load_traversal, save_traversal

FRONT = 5.0  # inner face of the wall the camera looks at
BOX = Box2(3.2, 0.6, 3.8, 1.4)  # cabinet footprint, 1.0 m tall


def room_scene() -> Scene:
    walls = [
        Box2(FRONT, -8, FRONT + 0.1, 8),
        Box2(-0.1, -8, 0, 8),
        Box2(0, -8.1, FRONT, -8),
        Box2(0, 8, FRONT, 8.1),
    ]
    cab = SceneObject(
        10,
        "cabinet",
        BOX.center,
        (0.6, 0.8, 1.0),
        0.0,
        (Geom("box", (*BOX.center, 0.5), (0.3, 0.4, 0.5), (0.7, 0.7, 0.7, 1)),),
    )
    return Scene(
        seed=0,
        bounds=Box2(-0.1, -8.1, FRONT + 0.1, 8.1),
        walls=walls,
        doors=[],
        rooms=[Room("r", Box2(0, -8, FRONT, 8))],
        objects=[cab],
    )


def raycast(cfg: SimConfig, cam: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Analytic z-depth and id per pixel for room_scene, camera at cam=(x, y) looking along +x."""
    fx, fy, cx, cy = cfg.intrinsics
    v, u = np.mgrid[0 : cfg.height, 0 : cfg.width].astype(np.float64)
    left, up = -(u - cx) / fx, -(v - cy) / fy  # ray per unit forward
    hits = []
    # front wall x = FRONT
    hits.append((np.full_like(u, FRONT - cam[0]), WALL_ID))
    # floor z = 0 and ceiling z = 2.5
    with np.errstate(divide="ignore"):
        hits.append((np.where(up < 0, h / -up, np.inf), FLOOR_ID))
        hits.append((np.where(up > 0, (2.5 - h) / up, np.inf), CEILING_ID))
    # cabinet: slab intersection of the ray (t = forward distance) with its box
    t0 = np.full_like(u, (BOX.xmin - cam[0]))
    t1 = np.full_like(u, (BOX.xmax - cam[0]))
    with np.errstate(divide="ignore", invalid="ignore"):
        ya, yb = (BOX.ymin - cam[1]) / left, (BOX.ymax - cam[1]) / left
        za, zb = (0.0 - h) / up, (1.0 - h) / up
    lo = np.maximum.reduce([t0, np.minimum(ya, yb), np.minimum(za, zb)])
    hi = np.minimum.reduce([t1, np.maximum(ya, yb), np.maximum(za, zb)])
    hits.append((np.where((hi >= lo) & (lo > 0), lo, np.inf), 10))
    depths = np.stack([d for d, _ in hits])
    best = np.argmin(depths, axis=0)
    ids = np.array([i for _, i in hits])[best]
    return np.take_along_axis(depths, best[None], 0)[0], ids


@pytest.fixture(scope="module")
def room_sim():
    sim = Simulator(room_scene())
    yield sim
    sim.close()


def test_depth_exact_to_1mm_and_ids_exact(room_sim: Simulator) -> None:
    cam = np.array([1.0, 0.0])
    obs = room_sim.render(pose=(*cam, 0.0))
    want_d, want_id = raycast(room_sim.cfg, cam, obs.camera_height)
    wall = (want_id == WALL_ID) & (obs.instances == WALL_ID)
    assert wall.sum() > 10000
    assert np.abs(obs.depth[wall] - (FRONT - cam[0])).max() < 1e-3
    cab = (want_id == 10) & (obs.instances == 10)
    assert cab.sum() > 500
    assert np.abs(obs.depth[cab] - want_d[cab]).max() < 1e-3
    # ids: disagreements only where a pixel centre lies on a silhouette edge
    bad = obs.instances != want_id
    assert bad.mean() < 0.003, f"{bad.sum()} pixels with the wrong id"
    edge = np.zeros_like(bad)
    edge[1:-1, 1:-1] = (want_id[1:-1, 1:-1] != want_id[:-2, 1:-1]) | (
        want_id[1:-1, 1:-1] != want_id[2:, 1:-1]
    )
    edge[1:-1, 1:-1] |= (want_id[1:-1, 1:-1] != want_id[1:-1, :-2]) | (
        want_id[1:-1, 1:-1] != want_id[1:-1, 2:]
    )
    assert not np.any(bad & ~edge)
    assert (
        obs.rgb.dtype == np.uint8
        and obs.depth.dtype == np.float32
        and obs.instances.dtype == np.int32
    )


def test_driving_into_wall_stops_without_penetration(room_sim: Simulator) -> None:
    room_sim.reset((3.0, -3.0, 0.0))
    collided = False
    for _ in range(60):  # 6 s at 0.5 m/s: would be 3 m, the wall is 2 m away
        collided |= room_sim.step(0.5, 0.0).collided
    x = room_sim.pose[0]
    r = room_sim.cfg.robot_radius
    assert collided
    assert FRONT - r - 0.01 < x <= FRONT - r + 0.01, f"penetration {x - (FRONT - r):.4f} m"
    assert abs(room_sim.pose[1] + 3.0) < 1e-3


def test_turning_in_place() -> None:
    sim = Simulator(room_scene())
    sim.reset((2.0, -3.0, 0.0))
    for _ in range(10):
        res = sim.step(0.0, 1.0)
    assert res.pose[2] == pytest.approx(1.0, abs=0.05)
    assert np.hypot(res.pose[0] - 2.0, res.pose[1] + 3.0) < 1e-3
    sim.close()


def frame_hash(seed: int) -> str:
    sim = Simulator(generate_scene(seed), SimConfig(width=160, height=120))
    room = generate_scene(seed).rooms[1].bounds
    obs = sim.render(pose=(*room.center, 0.7))
    sim.close()
    return hashlib.sha256(
        obs.rgb.tobytes() + obs.depth.tobytes() + obs.instances.tobytes()
    ).hexdigest()


def test_same_seed_same_frames_different_seed_differs() -> None:
    assert frame_hash(4) == frame_hash(4)
    assert frame_hash(4) != frame_hash(5)
    a, b = generate_scene(4), generate_scene(5)
    assert a.walls != b.walls and [o.geoms for o in a.objects] != [o.geoms for o in b.objects]


def test_traversal_round_trip_and_errors(tmp_path, room_sim: Simulator) -> None:
    route = np.stack([np.linspace(1.0, 3.0, 21), np.zeros(21), np.zeros(21)], axis=1)
    trav = render_traversal(room_sim, route)
    assert len(trav.poses) == 6 and trav.camera_height == room_sim.cfg.map_camera_height
    path = save_traversal(tmp_path / "t.npz", trav)
    back = load_traversal(path)
    assert np.array_equal(back.depth, trav.depth) and np.array_equal(back.instances, trav.instances)
    assert back.scene_seed == 0 and back.intrinsics.shape == (4,)
    assert back.scene_version == trav.scene_version == room_sim.scene.version
    # a file written before traversals recorded the generator reads as unknown (0)
    with np.load(path) as z:
        old = {k: z[k] for k in z.files if k != "scene_version"}
    np.savez(tmp_path / "old.npz", **old)
    assert load_traversal(tmp_path / "old.npz").scene_version == 0
    bad = tmp_path / "bad.npz"
    np.savez(bad, version=np.int64(1), rgb=trav.rgb)
    with pytest.raises(TraversalError, match="bad.npz"):
        load_traversal(bad)


def test_pushing_into_a_wall_corner_never_launches_the_robot() -> None:
    """Scene 100001 has a corner where two wall boxes meet; with condim-3 frictionless
    contacts the solver shot the robot away at ~1000 m/s there."""
    from services.sim.scene import generate_scene

    sim = Simulator(generate_scene(100001))
    sim.reset((10.17, 1.763, -0.398))
    for _ in range(40):
        before = sim.pose.copy()
        res = sim.step(0.5, -0.07, dt=0.1)
        assert np.hypot(*(res.pose[:2] - before[:2])) <= 0.5 * 0.1 + 1e-3
    assert res.collided
    assert 10.0 < sim.pose[0] < 10.44 - 0.18 + 0.01 and 1.58 + 0.18 - 0.01 < sim.pose[1] < 2.0
    sim.close()


def test_a_teach_run_with_back_views_looks_both_ways_from_every_frame(room_sim: Simulator) -> None:
    route = np.stack([np.linspace(1.0, 3.0, 21), np.zeros(21), np.zeros(21)], axis=1)
    ahead = render_traversal(room_sim, route)
    both = render_traversal(room_sim, route, back_views=True)
    assert len(both.poses) == 2 * len(ahead.poses)
    assert np.array_equal(both.depth[0::2], ahead.depth)  # the forward frames, unchanged
    assert np.allclose(both.poses[1::2, :2], ahead.poses[:, :2])
    assert np.allclose(np.abs(both.poses[1::2, 2]), np.pi)  # facing the other way
    h, w = both.depth.shape[1:]
    # facing -x, the centre pixel sees the back wall's inner face at x = 0
    centre = both.depth[1::2, h // 2, w // 2]
    assert np.allclose(centre, both.poses[1::2, 0], atol=0.05), centre


@pytest.mark.parametrize("version", [1, 2])
def test_colours_at_a_pose_do_not_depend_on_what_the_simulator_did_before(version: int) -> None:
    """A teach run drawn in a fresh simulator and one drawn after an episode began (reset,
    driving) must be the same pictures, or the segmenter sees two kinds of frames."""
    sim = Simulator(generate_scene(3, version=version))
    try:
        x, y = sim.scene.rooms[0].bounds.center
        pose = np.array([x, y, 0.7])
        fresh = sim.render(pose=pose, camera_height=1.3)
        sim.reset((x, y, 2.0))
        sim.step(0.3, 0.5)
        later = sim.render(pose=pose, camera_height=1.3)
        assert np.array_equal(fresh.depth, later.depth)
        assert np.array_equal(fresh.rgb, later.rgb)
    finally:
        sim.close()
