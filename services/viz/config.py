"""Typed configuration of the visualisation service (env prefix `IR_VIZ_`)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field
from pydantic_settings import SettingsConfigDict

from shared.bev import GridSpec
from shared.service import ServiceConfig

_BEV = GridSpec()  # the safety service's default grid; the BEV message carries no geometry


class VizConfig(ServiceConfig):
    """Server, recording, throttling and drawing knobs. The BEV extent must match the safety
    service's (`IR_SAFETY_FORWARD/BEHIND/LATERAL`): the cell size follows from the rows."""

    model_config = SettingsConfigDict(env_prefix="IR_VIZ_", extra="ignore")

    # Foxglove WebSocket server; loopback unless deliberately opened (no authentication).
    serve: bool = True
    host: str = "127.0.0.1"
    port: int = Field(8765, ge=0, le=65535)  # 0: any free port (logged)
    # MCAP recording of the same channels; "{time}" in the path becomes YYYYmmdd-HHMMSS.
    mcap_path: str | None = None
    mcap_overwrite: bool = False
    # Object graph: from a Goal's map_path, else this file.
    map_path: str | None = None
    graph_period_s: float = Field(5.0, gt=0)  # graph re-sent this often for late viewers
    # Throttling: one update per camera frame (new seq), at most max_hz on average per input
    # kind; repeats of one seq (the safety watchdog's stops) at most repeat_hz.
    max_hz: float = Field(10.0, gt=0)
    repeat_hz: float = Field(2.0, gt=0)
    trajectory_hz: float = Field(2.0, gt=0)
    trajectory_points: int = Field(5000, ge=2)  # oldest poses dropped beyond this
    trajectory_min_step: float = Field(0.02, ge=0)  # metres moved before a pose is kept
    # Images: the camera as JPEG (cheap, lossy) or PNG; the flat-coloured costmap and BEV
    # always as PNG, at `*_scale` times their message size (nearest neighbour).
    image_format: Literal["jpeg", "png"] = "jpeg"
    jpeg_quality: int = Field(80, ge=1, le=100)
    costmap_scale: int = Field(2, ge=1, le=8)
    bev_scale: int = Field(4, ge=1, le=8)
    # BEV geometry (robot frame), as the safety service's grid.
    bev_forward: float = Field(_BEV.forward, gt=0)
    bev_behind: float = Field(_BEV.behind, ge=0)
    bev_lateral: float = Field(_BEV.lateral, gt=0)
