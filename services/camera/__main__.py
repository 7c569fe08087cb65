"""Camera service entry point: `python -m services.camera` (settings from IR_CAMERA_* env)."""

from __future__ import annotations

from services.camera.config import CameraConfig
from services.camera.logic import CameraLogic
from shared.service import run_service


def build() -> tuple[CameraConfig, CameraLogic]:
    """This service's config from the environment and its logic (also what `intentreact
    graph` reads the declared dataflow from). The device or file opens on the first tick."""
    cfg = CameraConfig()
    return cfg, CameraLogic(cfg)


def main() -> None:
    run_service("camera", *build())


if __name__ == "__main__":
    main()
