"""The controller's waypoint methods behind one interface, picked by name from a registry:
the learned network (IntentReact / ObjectReact weights) and the RoboHop and TANGO baselines."""

from __future__ import annotations

import time
from collections import deque
from typing import Protocol

import numpy as np
import torch

from services.controller.costmap import costmap_from_guidance
from services.controller.model import WaypointNet, frozen, load_checkpoint
from shared.messages import CameraFrame, Guidance


class Method(Protocol):
    name: str  # what Waypoints.method reports
    uses_intent: bool
    needs_frames: bool

    def waypoints(
        self, g: Guidance, intent: tuple[float, float], frame: CameraFrame | None
    ) -> np.ndarray: ...


class NetworkMethod:
    """Costmap -> WaypointNet (traced and frozen) under inference_mode; the weights decide
    IntentReact or ObjectReact."""

    needs_frames = False

    def __init__(self, model: WaypointNet) -> None:
        self.model = model.eval()
        self.net = frozen(self.model)  # the same waypoints without the module calls
        self.uses_intent = model.cfg.conditioning != "none"
        self.name = "intentreact" if self.uses_intent else "objectreact"
        self.costmap_ms: deque[float] = deque(maxlen=512)
        self.infer_ms: deque[float] = deque(maxlen=512)

    def waypoints(
        self, g: Guidance, intent: tuple[float, float], frame: CameraFrame | None
    ) -> np.ndarray:
        t0 = time.perf_counter()
        cmap = costmap_from_guidance(g)
        t1 = time.perf_counter()
        with torch.inference_mode():
            x = torch.from_numpy(cmap)[None]  # (1, 8, 60, 80)
            z = torch.tensor([intent], dtype=torch.float32)  # (1, 2)
            rem = torch.tensor([g.remaining], dtype=torch.float32)  # (1,)
            wp = self.net(x, z, rem)[0].numpy().astype(np.float32)  # (10, 4)
        self.costmap_ms.append((t1 - t0) * 1e3)
        self.infer_ms.append((time.perf_counter() - t1) * 1e3)
        return wp


class RoboHopMethod:
    name, uses_intent, needs_frames = "robohop", False, False

    def waypoints(
        self, g: Guidance, intent: tuple[float, float], frame: CameraFrame | None
    ) -> np.ndarray:
        from services.controller.baselines.robohop import robohop_waypoints

        return robohop_waypoints(g)


class TangoMethod:
    name, uses_intent, needs_frames = "tango", False, True

    def __init__(self) -> None:
        from services.controller.baselines.tango import Tango

        self.tango = Tango()

    def waypoints(
        self, g: Guidance, intent: tuple[float, float], frame: CameraFrame | None
    ) -> np.ndarray:
        from services.controller.baselines.robohop import robohop_waypoints

        if frame is None:  # no depth yet: TANGO's own fallback
            return robohop_waypoints(g)
        return self.tango.plan(g, frame).waypoints


def network_from(weights) -> NetworkMethod:
    return NetworkMethod(load_checkpoint(weights).build())


REGISTRY = {
    "network": lambda cfg: network_from(cfg.weights),
    "robohop": lambda cfg: RoboHopMethod(),
    "tango": lambda cfg: TangoMethod(),
}
