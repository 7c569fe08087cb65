"""Camera, robot and physics parameters of the simulator (a plain validated dataclass)."""

from __future__ import annotations

import math
from dataclasses import dataclass

SCENE_VERSIONS = (1, 2)  # procedural generator versions; 1 made the committed benchmark


@dataclass(frozen=True)
class SimConfig:
    width: int = 320
    height: int = 240
    hfov_deg: float = 120.0  # as in the ObjectReact benchmark
    camera_height: float = 0.4  # robot camera
    map_camera_height: float = 1.3  # teach-run (mapping) camera
    robot_radius: float = 0.18
    physics_dt: float = 0.01  # MuJoCo timestep; one command step spans several
    step_dt: float = 0.1  # default duration of one (v, w) command
    max_force: float = 150.0  # N, velocity-actuator force limit: contact must be able to stop it
    extent: float = 10.0  # fixed <statistic extent>: znear/zfar are fractions of it
    znear: float = 0.02  # metres
    zfar: float = 60.0  # metres
    scene_version: int = 1  # procedural generator version, one of SCENE_VERSIONS

    def __post_init__(self) -> None:
        if self.width < 8 or self.height < 8:
            raise ValueError(
                f"SimConfig: render size {self.width}x{self.height} too small; use >= 8x8"
            )
        if not 10.0 <= self.hfov_deg < 170.0:
            raise ValueError(f"SimConfig.hfov_deg={self.hfov_deg} must be in [10, 170)")
        if self.scene_version not in SCENE_VERSIONS:
            raise ValueError(
                f"SimConfig.scene_version={self.scene_version!r} must be one of {SCENE_VERSIONS}"
            )
        if self.step_dt < self.physics_dt:
            raise ValueError(
                f"SimConfig.step_dt={self.step_dt} must be >= physics_dt={self.physics_dt}"
            )

    @property
    def intrinsics(self) -> tuple[float, float, float, float]:
        """(fx, fy, cx, cy) in pixels; integer pixel index u has its centre at u, so cx = (W - 1) / 2."""
        fx = (self.width / 2) / math.tan(math.radians(self.hfov_deg) / 2)
        return (fx, fx, (self.width - 1) / 2, (self.height - 1) / 2)

    @property
    def vfov_deg(self) -> float:
        fy = self.intrinsics[1]
        return math.degrees(2 * math.atan((self.height / 2) / fy))
