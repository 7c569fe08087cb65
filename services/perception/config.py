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
    # GT localisation to a map image: "position" = nearest by 2-D position only (ObjectReact's
    # GT localiser, the paper's GT-PR); "pose" = position + heading_weight * |yaw difference|;
    # "shared" = the image sharing the most visible instances (ties: nearest by pose).
    localize: Literal["position", "pose", "shared"] = "pose"
    heading_weight: float = Field(0.5, ge=0)  # metres per radian, for "pose" and "shared"
    match_window: int = Field(10, ge=0)  # map images either side of the localised one
    structure_ids: list[int] = list(STRUCTURE_IDS)  # never objects: culled like the map does
