"""A stand-in controller process for the Zenoh tests: holds the `health/controller`
liveliness token and publishes straight-ahead waypoints at 20 Hz until killed."""

from __future__ import annotations

import time

import numpy as np

from shared import keys
from shared.bus import Bus, BusSettings
from shared.messages import Waypoints


def main() -> None:
    settings = BusSettings()
    wp = np.zeros((10, 4), np.float32)
    wp[:, 0] = np.arange(1, 11) * 0.2
    wp[:, 2] = 1.0
    with Bus(settings) as bus:
        token = bus.token(keys.health("controller"))  # kept referenced: undeclared on GC
        seq = 0
        while True:
            bus.publish(
                keys.WAYPOINTS,
                Waypoints(robot_id=settings.robot_id, seq=seq, stamp=time.time(), waypoints=wp),
            )
            seq += 1
            time.sleep(0.05)  # a fixed-rate publisher, not a test wait
        del token


if __name__ == "__main__":
    main()
