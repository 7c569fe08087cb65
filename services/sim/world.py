"""The simulated robot in a scene: unicycle base with real contact, and its cameras."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from services.sim.mjcf import scene_assets, scene_to_mjcf
from services.sim.render import (
    Renderer,  # selects the GL backend before mujoco is imported
    mujoco,
)
from services.sim.shapes import Scene
from services.sim.sim_config import SimConfig
from shared.geometry import wrap_angle


@dataclass(frozen=True)
class StepResult:
    pose: np.ndarray  # (3,) x, y, yaw
    collided: bool  # robot touched a wall or furniture during the step
    displacement: float  # metres travelled in the plane during the step


@dataclass(frozen=True)
class Observation:
    rgb: np.ndarray | None  # (H, W, 3) uint8; None when rendered without colour
    depth: np.ndarray  # (H, W) float32 z-depth metres
    instances: np.ndarray  # (H, W) int32 instance ids
    pose: np.ndarray  # (3,) camera pose x, y, yaw
    intrinsics: tuple[float, float, float, float]
    camera_height: float


class Simulator:
    """MuJoCo world for one scene. Not thread safe: one Simulator per thread."""

    def __init__(self, scene: Scene, cfg: SimConfig | None = None):
        self.scene, self.cfg = scene, cfg or SimConfig()
        xml, assets = scene_to_mjcf(scene, self.cfg), scene_assets(scene)
        self.model = (
            mujoco.MjModel.from_xml_string(xml, assets=assets)
            if assets
            else mujoco.MjModel.from_xml_string(xml)
        )
        self.data = mujoco.MjData(self.model)
        # Light directions are computed by mj_forward (mj_camlight), not by the mj_kinematics
        # `render` calls: without this, frames drawn before the first `reset` lack the scene's
        # directional light, and a teach run's colours would depend on whether an episode ran.
        mujoco.mj_forward(self.model, self.data)
        self._robot_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "robot")
        self._cam_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, "eye")
        self._renderer: Renderer | None = None

    # -- base -------------------------------------------------------------------------------
    @property
    def pose(self) -> np.ndarray:
        q = self.data.qpos
        return np.array([q[0], q[1], wrap_angle(float(q[2]))])

    def reset(self, pose: tuple[float, float, float] | np.ndarray) -> np.ndarray:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:3] = np.asarray(pose, dtype=np.float64)
        mujoco.mj_forward(self.model, self.data)
        return self.pose

    def _in_contact(self) -> bool:
        n = self.data.ncon
        if not n:
            return False
        c = self.data.contact
        return bool(np.any((c.geom1[:n] == self._robot_geom) | (c.geom2[:n] == self._robot_geom)))

    def step(self, v: float, w: float, dt: float | None = None) -> StepResult:
        """Drive with forward speed v (m/s) and turn rate w (rad/s) for dt seconds."""
        dt = self.cfg.step_dt if dt is None else dt
        n = max(1, round(dt / self.cfg.physics_dt))
        model, data = self.model, self.data
        qpos, ctrl = data.qpos, data.ctrl  # views of the state mj_step updates in place
        collided, travelled = False, 0.0
        px, py = float(qpos[0]), float(qpos[1])
        for _ in range(n):
            yaw = float(qpos[2])
            # unicycle: commanded body velocity expressed in the world frame of the slide joints
            ctrl[:] = (v * math.cos(yaw), v * math.sin(yaw), w)
            mujoco.mj_step(model, data)
            collided |= self._in_contact()
            x, y = float(qpos[0]), float(qpos[1])
            travelled += float(np.hypot(x - px, y - py))
            px, py = x, y
        return StepResult(self.pose, collided, travelled)

    # -- camera -----------------------------------------------------------------------------
    def render(
        self, pose: np.ndarray | None = None, camera_height: float | None = None, rgb: bool = True
    ) -> Observation:
        """Render at `pose` (default: the robot's) and `camera_height` (default: robot camera).
        `rgb=False` skips the colour pass (Observation.rgb is None); depth and instances are
        the same bit for bit."""
        pose = self.pose if pose is None else np.asarray(pose, dtype=np.float64)
        h = self.cfg.camera_height if camera_height is None else float(camera_height)
        if self._renderer is None:
            self._renderer = Renderer(self.model, self.cfg.width, self.cfg.height)
        x, y, yaw = (float(p) for p in pose)
        c, s = math.cos(yaw), math.sin(yaw)
        # MuJoCo camera looks along its -z with +y up; columns of xmat = camera x, y, z axes in world
        cam_x, cam_y, cam_z = (s, -c, 0.0), (0.0, 0.0, 1.0), (-c, -s, 0.0)
        mujoco.mj_kinematics(self.model, self.data)
        self.data.cam_xpos[self._cam_id] = (x, y, h)
        self.data.cam_xmat[self._cam_id] = np.array([cam_x, cam_y, cam_z]).T.reshape(-1)
        colour, depth, instances = self._renderer.render(self.data, rgb)
        return Observation(colour, depth, instances, pose.copy(), self.cfg.intrinsics, h)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
