"""Embedded Zenoh router (a Python session in router mode) for local runs: no zenohd needed.

python -m shared.router            # listens on IR_LISTEN, default tcp/127.0.0.1:7447
"""

from __future__ import annotations

import logging
import signal
import threading

import zenoh

from shared.bus import BusSettings, zenoh_config
from shared.service import setup_logging


def router_settings(listen: list[str] | None = None) -> BusSettings:
    s = BusSettings()
    return s.model_copy(
        update={
            "mode": "router",
            "listen": listen or s.listen or ["tcp/127.0.0.1:7447"],
            "connect": [],
        }
    )


def main() -> None:
    setup_logging("INFO")
    log = logging.getLogger("intentreact.router")
    settings = router_settings()
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with zenoh.open(zenoh_config(settings)) as session:
        log.info("service=router listen=%s zid=%s up", settings.listen, session.zid())
        stop.wait()
    log.info("service=router stopped")


if __name__ == "__main__":
    main()
