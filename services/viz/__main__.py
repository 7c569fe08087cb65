"""Run the visualisation service: `python -m services.viz` (config from IR_VIZ_* / IR_*).
Open ws://127.0.0.1:8765 in Foxglove (docs/viz.md)."""

from __future__ import annotations

import logging

from services.viz.config import VizConfig
from services.viz.logic import VizLogic
from shared.service import run_service, setup_logging


def build() -> tuple[VizConfig, VizLogic]:
    """This service's config from the environment and its logic (also what `intentreact
    graph` reads the declared dataflow from). No server yet: `main` attaches the sink."""
    cfg = VizConfig()
    return cfg, VizLogic(cfg)


def main() -> None:
    from services.viz.logic import TOPICS
    from services.viz.sink import FoxgloveSink

    cfg, logic = build()
    setup_logging(cfg.log_level)
    try:
        sink = FoxgloveSink(cfg, TOPICS)
    except Exception as e:  # port taken, MCAP file exists or unwritable: say which, exit
        logging.getLogger("intentreact.viz").error(
            "service=viz cannot start: %s (host=%s port=%s mcap=%s)",
            e,
            cfg.host,
            cfg.port,
            cfg.mcap_path,
        )
        raise SystemExit(2) from e
    logic.sink = sink
    try:
        run_service("viz", cfg, logic)
    finally:
        sink.close()


if __name__ == "__main__":
    main()
