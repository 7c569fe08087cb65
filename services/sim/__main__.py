"""Simulator service entry point: `python -m services.sim` (settings from IR_SIM_* env)."""

from __future__ import annotations

from services.sim.config import SimServiceConfig
from services.sim.logic import SimLogic
from shared.service import run_service


def build() -> tuple[SimServiceConfig, SimLogic]:
    """This service's config from the environment and its logic (also what `intentreact
    graph` reads the declared dataflow from)."""
    cfg = SimServiceConfig()
    return cfg, SimLogic(cfg)


def main() -> None:
    run_service("sim", *build())


if __name__ == "__main__":
    main()
