"""Camera service settings (env prefix IR_CAMERA_)."""

from __future__ import annotations

from pydantic import Field, field_validator
from pydantic_settings import SettingsConfigDict

from shared.service import ServiceConfig


class CameraConfig(ServiceConfig):
    model_config = SettingsConfigDict(env_prefix="IR_CAMERA_", extra="ignore")

    source: str = "0"  # an OpenCV device index ("0") or a video file path
    rate_hz: float = Field(10.0, gt=0)  # frames published per second
    loop: bool = False  # video file: start over at the end (else publish nothing more)
    width: int = Field(320, ge=8)  # frames are resized to width x height
    height: int = Field(240, ge=8)
    hfov_deg: float = Field(120.0, gt=0, lt=180)  # intrinsics from this when none are given
    intrinsics: list[float] | None = None  # fx, fy, cx, cy at width x height
    camera_height: float = Field(0.4, gt=0)  # metres above the floor
    # Aligned sequences, one entry per video frame: a folder of files (sorted by name) or one
    # .npy stack. Depth: 16-bit PNG in depth_scale units (mm by default) or float .npy metres.
    depth_path: str | None = None
    depth_scale: float = Field(0.001, gt=0)
    instances_path: str | None = None  # int PNG / .npy instance ids (else all 0 = nothing)
    poses_path: str | None = None  # .npy (T, 3) x, y, yaw per frame (else all zero)
    send_rgb: bool = True

    @field_validator("intrinsics")
    @classmethod
    def _four(cls, v: list[float] | None) -> list[float] | None:
        if v is not None and len(v) != 4:
            raise ValueError(f"IR_CAMERA_INTRINSICS needs fx, fy, cx, cy; got {v}")
        return v
