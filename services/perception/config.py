"""Perception service settings (env prefix IR_PERCEPTION_)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field
from pydantic_settings import SettingsConfigDict

from shared.conventions import STRUCTURE_IDS
from shared.service import ServiceConfig


class PerceptionConfig(ServiceConfig):
    model_config = SettingsConfigDict(env_prefix="IR_PERCEPTION_", extra="ignore")

    map_path: str | None = None  # also set / changed live by a Goal message with map_path
    localize: Literal["pose", "shared"] = "pose"  # GT-nearest pose, or most shared instances
    heading_weight: float = Field(0.5, ge=0)  # metres per radian in the pose distance
    match_window: int = Field(10, ge=0)  # map images either side of the localised one
    structure_ids: list[int] = list(STRUCTURE_IDS)  # never objects: culled like the map does
