"""Run the safety service: `python -m services.safety` (config from IR_SAFETY_* / IR_*)."""

from __future__ import annotations

from services.safety.config import SafetyConfig
from services.safety.logic import SafetyLogic
from shared.service import run_service


def build() -> tuple[SafetyConfig, SafetyLogic]:
    """This service's config from the environment and its logic (also what `intentreact
    graph` reads the declared dataflow from)."""
    cfg = SafetyConfig()
    return cfg, SafetyLogic(cfg)


def main() -> None:
    run_service("safety", *build())


if __name__ == "__main__":
    main()
