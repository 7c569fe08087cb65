"""Run the planner service: python -m services.planner"""

from __future__ import annotations

from services.planner.config import PlannerConfig
from services.planner.logic import PlannerLogic
from shared.service import run_service


def build() -> tuple[PlannerConfig, PlannerLogic]:
    """This service's config from the environment and its logic (also what `intentreact
    graph` reads the declared dataflow from)."""
    cfg = PlannerConfig()
    return cfg, PlannerLogic(cfg)


def main() -> None:
    run_service("planner", *build())


if __name__ == "__main__":
    main()
