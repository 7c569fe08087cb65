"""Simulator service entry point: `python -m services.sim` (settings from IR_SIM_* env)."""

from services.sim.config import SimServiceConfig
from services.sim.logic import SimLogic
from shared.service import run_service


def main() -> None:
    cfg = SimServiceConfig()
    run_service("sim", cfg, SimLogic(cfg))


if __name__ == "__main__":
    main()
