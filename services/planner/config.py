"""Planner service settings (env prefix IR_PLANNER_)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field
from pydantic_settings import SettingsConfigDict

from shared.service import ServiceConfig


class PlannerConfig(ServiceConfig):
    model_config = SettingsConfigDict(env_prefix="IR_PLANNER_", extra="ignore")

    map_path: str | None = None  # a Goal message with map_path replaces it live
    goal_object: int | None = None  # a Goal message replaces it live
    outlier: float = Field(1000.0, gt=0)  # distance of unmatched / unreachable instances
    intent_bias_deg: float = 0.0  # constant angular bias on the planner intent (paper §IV-D)
    # what the intent points at: "node" = the 2-hop node's 3-D point (the paper); "route" = the
    # teach-run camera position 1-3 route_lookahead_m from the robot nearest that point
    # (teach-run positions are where the robot could drive)
    intent_target: Literal["node", "route"] = "node"
    route_lookahead_m: float = Field(1.0, gt=0)
    intent_ttl_s: float = Field(1.0, gt=0)  # lifetime of each published intent
    localized_widen: int = Field(3, ge=0)  # map images searched around an empty localised one
    plan_cache_size: int = Field(8, ge=1)  # Dijkstra results kept per (map, goal)
