"""Run the controller service: python -m services.controller"""

from __future__ import annotations

from services.controller.config import ControllerConfig
from services.controller.logic import ControllerLogic
from shared.service import run_service


def build() -> tuple[ControllerConfig, ControllerLogic]:
    """This service's config from the environment and its logic (also what `intentreact
    graph` reads the declared dataflow from)."""
    cfg = ControllerConfig()
    return cfg, ControllerLogic(cfg)


def main() -> None:
    run_service("controller", *build())


if __name__ == "__main__":
    main()
