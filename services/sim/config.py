"""Simulator service settings (env prefix IR_SIM_)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field
from pydantic_settings import SettingsConfigDict

from services.sim.base_error import MAX_SIGMA
from services.sim.episodes import TASKS
from shared.service import ServiceConfig


class SimServiceConfig(ServiceConfig):
    model_config = SettingsConfigDict(env_prefix="IR_SIM_", extra="ignore")

    mode: Literal["lockstep", "realtime", "replay"] = "lockstep"
    scene_seed: int = Field(0, ge=0)  # episode loaded at start (SimReset changes it)
    scene_version: int = Field(2, ge=1, le=2)  # procedural generator: 2 HM3D-like, 1 the first
    task: str = "imitate"
    episode_index: int = Field(0, ge=0)
    heading_offset_deg: float | None = None  # rotate the start heading, e.g. 180 (Opposite)
    camera_hz: float = Field(10.0, gt=0)  # realtime/replay frame rate
    step_dt: float = Field(0.1, gt=0)  # simulated seconds per command in lock-step
    # realtime: no command this long -> the base stops (at the next 10 Hz tick: <= 300 ms)
    cmd_timeout_s: float = Field(0.2, gt=0)
    resend_s: float = Field(1.0, gt=0)  # lock-step: re-send the frame when no command came
    wait_for_reset: bool = False  # lock-step: publish nothing until the first SimReset
    max_steps: int = Field(300, gt=0)
    # how far the base strays from its commands (relative sigma, services/sim/base_error.py):
    # 0 drives them exactly; e.g. 0.05 tests what integrates the commands against drift
    base_error: float = Field(0.0, ge=0.0, le=MAX_SIGMA)
    # publish the base's measured motion on base/odom (services/sim/odometry.py), with this
    # relative error; None (the default): the base has no odometry, as before
    odometry: float | None = Field(None, ge=0.0, le=MAX_SIGMA)
    send_rgb: bool = True
    # false: the camera frame carries RGB + depth only, as a real robot's camera; the true
    # pose and instance ids stay on sim/truth, for evaluation (estimated perception)
    send_truth: bool = True
    width: int = Field(320, ge=8)
    height: int = Field(240, ge=8)
    hfov_deg: float = 120.0
    camera_height: float = 0.4
    replay_path: str | None = None  # traversal .npz published as a mock camera in replay mode

    def model_post_init(self, _ctx: object) -> None:
        if self.task not in TASKS:
            raise ValueError(f"IR_SIM_TASK={self.task!r} is not a task; choose one of {TASKS}")
        if self.mode == "replay" and not self.replay_path:
            raise ValueError("IR_SIM_MODE=replay needs IR_SIM_REPLAY_PATH=<traversal .npz>")
