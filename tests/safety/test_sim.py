"""Safety in the MuJoCo simulator: BEV agrees with the true occupancy, and a controller that
always drives straight ahead never brings the robot into contact (20 random starts).

Contact runs at 160x120 (half the default resolution, every pixel used) to keep the test
fast; the BEV agreement check uses the default 320x240 camera."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.safety.config import SafetyConfig
from services.safety.control_law import Limits, control_law
from services.safety.logic import SafetyLogic
from shared import keys
from shared.bev import FREE, OBSTACLE, BevBuilder, BevParams
from shared.geometry import points_robot_to_world as robot_to_world
from shared.messages import CameraFrame, Waypoints

sim_mod = pytest.importorskip("services.sim.world")
from services.sim.occupancy import ROBOT_TOP, inflate, occupancy_grid  # noqa: E402
from services.sim.scene import generate_scene  # noqa: E402
from services.sim.sim_config import SimConfig  # noqa: E402

Simulator = sim_mod.Simulator


def true_obstacle_cells(bev, pose, fine) -> np.ndarray:
    """BEV cells that overlap a truly blocking geom (5x5 samples per cell on a 1 cm truth
    grid) — the same meaning as a BEV obstacle cell: 'some obstacle surface is in here'."""
    cx, cy = bev.spec.centers()
    occ = np.zeros(cx.shape, bool)
    for ox in np.arange(-0.02, 0.021, 0.01):
        for oy in np.arange(-0.02, 0.021, 0.01):
            pts = robot_to_world(np.stack([cx.ravel() + ox, cy.ravel() + oy], 1), tuple(pose))
            occ |= fine.occupied[tuple(fine.to_cell(pts).T)].reshape(cx.shape)
    return occ


def feasible_starts(scene, n: int, rng: np.random.Generator, clearance: float = 0.25):
    grid = occupancy_grid(scene, 0.05)
    ok = np.argwhere(~inflate(grid.occupied, clearance, 0.05))
    for _ in range(n):
        xy = grid.to_world(ok[rng.integers(len(ok))][None])[0]
        yield np.array([xy[0], xy[1], rng.uniform(-math.pi, math.pi)])


def test_bev_obstacles_match_true_occupancy_in_view() -> None:
    # Height band = what the sim counts as blocking (geoms starting below ROBOT_TOP).
    builder = BevBuilder(BevParams(robot_height=ROBOT_TOP, height_margin=0.0))
    rng = np.random.default_rng(0)
    ious = []
    for seed in (1, 2, 3, 5, 8):
        scene = generate_scene(seed)
        sim = Simulator(scene)
        fine = occupancy_grid(scene, 0.01)
        for pose in feasible_starts(scene, 4, rng):
            obs = sim.render(pose)
            bev = builder.build(obs.depth, obs.intrinsics, obs.camera_height)
            mine = bev.state == OBSTACLE
            visible = (bev.state == FREE) | mine  # what this frame observed
            truth = true_obstacle_cells(bev, pose, fine) & visible
            assert truth.sum() > 20  # every view sees some wall or furniture
            ious.append((mine & truth).sum() / (mine | truth).sum())
        sim.close()
    ious = np.array(ious)
    # Measured: mean 0.965, min 0.847 (grazing wall views); 16 of 20 views >= 0.9.
    assert ious.mean() >= 0.93, ious
    assert (ious >= 0.9).mean() >= 0.75, ious
    assert ious.min() >= 0.8, ious


def drive_straight(sim, logic, pose, steps: int) -> tuple[bool, float]:
    """Controller stand-in: always the same straight-ahead waypoints. Returns (touched,
    distance travelled)."""
    sim.reset(pose)
    wp = np.zeros((10, 4), np.float32)
    wp[:, 0] = np.arange(1, 11) * 0.2
    wp[:, 2] = 1.0
    touched, travelled = False, 0.0
    for k in range(steps):
        t = k * sim.cfg.step_dt
        obs = sim.render()
        frame = CameraFrame(
            seq=k,
            stamp=t,
            depth=obs.depth,
            instances=obs.instances,
            intrinsics=obs.intrinsics,
            camera_height=obs.camera_height,
            pose=tuple(float(v) for v in obs.pose),
        )
        logic.handle(keys.FRAME, frame, t)
        ((_, cmd),) = logic.handle(keys.WAYPOINTS, Waypoints(seq=k, stamp=t, waypoints=wp), t)
        step = sim.step(cmd.v, cmd.w)
        touched |= step.collided
        travelled += step.displacement
    return touched, travelled


def test_straight_ahead_controller_never_touches_from_20_random_starts() -> None:
    cfg = SimConfig(width=160, height=120)
    scene = generate_scene(4)
    sim = Simulator(scene, cfg)
    logic = SafetyLogic(SafetyConfig(pixel_stride=1, publish_bev=False))
    starts = list(feasible_starts(scene, 20, np.random.default_rng(7)))
    travelled = []
    for pose in starts:
        logic.memory.clear()
        touched, dist = drive_straight(sim, logic, pose, steps=50)
        assert not touched, f"robot touched an obstacle from start {pose}"
        travelled.append(dist)
    # The runs are meaningful: the robot really drives, and without the safety layer the
    # same command hits something from most of these starts.
    assert np.median(travelled) > 0.5
    hits = 0
    for pose in starts:
        sim.reset(pose)
        hit = False
        for _ in range(50):
            v, w = control_law((2.0, 0.0), limits=Limits(smoothing=1.0))
            hit |= sim.step(v, w).collided
        hits += hit
    assert hits >= 10
    sim.close()
