"""Run the perception service: python -m services.perception (IR_PERCEPTION_MODE=gt|estimated)"""

from __future__ import annotations

from services.perception.config import PerceptionConfig
from services.perception.logic import PerceptionLogic
from shared.service import Logic, run_service


def logic_for(cfg: PerceptionConfig) -> Logic:
    """GT perception, or the estimated pipeline (its weights load here, once)."""
    if cfg.mode == "estimated":
        from services.perception.estimated_logic import EstimatedPerceptionLogic

        return EstimatedPerceptionLogic(cfg)
    return PerceptionLogic(cfg)


def build() -> tuple[PerceptionConfig, Logic]:
    """This service's config from the environment and its logic (also what `intentreact
    graph` reads the declared dataflow from)."""
    cfg = PerceptionConfig()
    return cfg, logic_for(cfg)


def main() -> None:
    run_service("perception", *build())


if __name__ == "__main__":
    main()
