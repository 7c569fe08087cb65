"""Controller service settings (env prefix IR_CONTROLLER_)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field
from pydantic_settings import SettingsConfigDict

from shared.service import ServiceConfig

WEIGHTS_DIR = Path(__file__).resolve().parents[2] / "weights"


class ControllerConfig(ServiceConfig):
    model_config = SettingsConfigDict(env_prefix="IR_CONTROLLER_", extra="ignore")

    method: Literal["network", "robohop", "tango"] = "network"  # the baselines need no weights
    weights: Path = WEIGHTS_DIR / "v2" / "intentreact.pt"  # objectreact.pt: the no-intent baseline
    # torch intra-op threads, fixed so latency is predictable. 1, not 2: on a shared 2-core box
    # two threads oversubscribe (measured p50 56 ms vs 2.5 ms with one, bench/controller.py).
    threads: int = Field(1, ge=1, le=16)
    sources: list[str] = ["planner", "goal", "operator"]  # intent/<source> keys subscribed
    default_source: str = "planner"  # selected until an intent/select arrives
    # a guidance frame without a valid intent uses the planner's last intent for its ttl
    # (counted from receipt on this host's clock); lock-step evaluation turns it off so that
    # its trajectories never depend on wall-clock timing
    hold_planner_intent: bool = True
