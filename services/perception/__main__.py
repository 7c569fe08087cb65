"""Run the GT perception service: python -m services.perception"""

from __future__ import annotations

from services.perception.config import PerceptionConfig
from services.perception.logic import PerceptionLogic
from shared.service import run_service


def build() -> tuple[PerceptionConfig, PerceptionLogic]:
    """This service's config from the environment and its logic (also what `intentreact
    graph` reads the declared dataflow from)."""
    cfg = PerceptionConfig()
    return cfg, PerceptionLogic(cfg)


def main() -> None:
    run_service("perception", *build())


if __name__ == "__main__":
    main()
