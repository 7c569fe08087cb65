"""What the integration tests share: the simulator's truth collected from a subscription."""

from __future__ import annotations

import threading

from shared import codec
from shared.messages import SimTruth


class Truths:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.items: list[SimTruth] = []

    def on(self, _key: str, payload: bytes) -> None:
        t = codec.decode(payload, SimTruth)
        with self.lock:
            self.items.append(t)

    def after(self, t0: float) -> list[SimTruth]:
        with self.lock:
            return [t for t in self.items if t.stamp > t0]
