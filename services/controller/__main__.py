"""Run the controller service: python -m services.controller"""

from services.controller.config import ControllerConfig
from services.controller.logic import ControllerLogic
from shared.service import run_service


def main() -> None:
    cfg = ControllerConfig()
    run_service("controller", cfg, ControllerLogic(cfg))


if __name__ == "__main__":
    main()
