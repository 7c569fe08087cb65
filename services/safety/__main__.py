"""Run the safety service: `python -m services.safety` (config from IR_SAFETY_* / IR_*)."""

from __future__ import annotations

from services.safety.config import SafetyConfig
from services.safety.logic import SafetyLogic
from shared.service import run_service


def main() -> None:
    cfg = SafetyConfig()
    run_service("safety", cfg, SafetyLogic(cfg))


if __name__ == "__main__":
    main()
