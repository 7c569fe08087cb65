"""Run the planner service: python -m services.planner"""

from services.planner.config import PlannerConfig
from services.planner.logic import PlannerLogic
from shared.service import run_service


def main() -> None:
    cfg = PlannerConfig()
    run_service("planner", cfg, PlannerLogic(cfg))


if __name__ == "__main__":
    main()
