"""The safety service as a real process on Zenoh: kill -9 of the controller -> stop within
300 ms; stale depth -> stop; inputs back -> driving resumes."""

from __future__ import annotations

import threading
import time

import numpy as np

from services.safety.synthetic import default_intrinsics, render_depth
from shared import keys
from shared.messages import CameraFrame, VelocityCommand
from shared.procs import wait_until

CONTROLLER = "tests.safety.straight_controller"


class Camera:
    """Publishes an empty-floor depth frame at 20 Hz from a thread while `on` is set."""

    def __init__(self, bus) -> None:
        self.bus, self.on, self.quit = bus, threading.Event(), threading.Event()
        intr = default_intrinsics(160, 120)
        self.depth = render_depth([], 160, 120, intr)
        self.intr = intr
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        seq = 0
        while not self.quit.wait(0.05):
            if self.on.is_set():
                seq += 1
                self.bus.publish(
                    keys.FRAME,
                    CameraFrame(
                        robot_id=self.bus.robot_id,
                        seq=seq,
                        stamp=time.time(),
                        depth=self.depth,
                        instances=np.zeros(self.depth.shape, np.int32),
                        intrinsics=self.intr,
                    ),
                )

    def close(self) -> None:
        self.quit.set()
        self.thread.join(2)


def next_cmd(chan, pred, timeout: float) -> tuple[VelocityCommand, float]:
    """First command satisfying `pred`, with its arrival time."""

    def got():
        msg = chan.try_recv()
        return (msg, time.time()) if msg is not None and pred(msg) else None

    return wait_until(got, timeout, "a matching safety command", step=0.002)


def driving(m: VelocityCommand) -> bool:
    return not m.stopped and m.v > 0


def test_watchdog_over_zenoh(cluster) -> None:
    cluster.start("safety", "services.safety", {"IR_SAFETY_DEPTH_TIMEOUT_S": "0.3"})
    controller = cluster.start("controller", CONTROLLER)
    with cluster.bus() as bus:
        chan = bus.channel(keys.CMD, VelocityCommand, size=256)
        camera = Camera(bus)
        try:
            camera.on.set()
            next_cmd(chan, driving, 30)

            # kill -9 of the controller: its liveliness token goes, the stop comes at once.
            controller.kill9()
            t_kill = time.time()
            cmd, t = next_cmd(chan, lambda m: m.stopped, 5)
            assert cmd.reason == "controller_lost", cmd.reason
            assert t - t_kill < 0.3, f"stop came {t - t_kill:.3f}s after kill -9"

            controller = cluster.start("controller", CONTROLLER)
            next_cmd(chan, driving, 30)  # back: drives again

            camera.on.clear()  # depth goes stale
            t_off = time.time()
            cmd, t = next_cmd(chan, lambda m: m.stopped, 5)
            assert cmd.reason == "stale_depth", cmd.reason
            assert t - t_off < 0.3 + 0.2  # timeout plus a tick and transport
            camera.on.set()
            next_cmd(chan, driving, 10)
        finally:
            camera.close()
