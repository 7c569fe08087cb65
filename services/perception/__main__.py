"""Run the GT perception service: python -m services.perception"""

from services.perception.config import PerceptionConfig
from services.perception.logic import PerceptionLogic
from shared.service import run_service


def main() -> None:
    cfg = PerceptionConfig()
    run_service("perception", cfg, PerceptionLogic(cfg))


if __name__ == "__main__":
    main()
