"""Controller logic: Guidance -> waypoints of the configured method (the FiLM network by
default) with the intent of the operator-selected source (docs/architecture.md).
Pure: messages in, messages out, no Zenoh."""

from __future__ import annotations

import logging

import numpy as np
import torch

from services.controller.config import ControllerConfig
from services.controller.intents import IntentSelector
from services.controller.methods import REGISTRY, Method, NetworkMethod
from services.controller.model import WaypointNet
from shared import keys
from shared.conventions import COSTMAP_SHAPE, N_WAYPOINTS
from shared.messages import CameraFrame, Guidance, Intent, IntentSelect, Message, Waypoints
from shared.service import Logic, Reject

log = logging.getLogger("intentreact.controller")

# x, y, cos, sin in the robot frame: square to the left, so the safety layer turns on the spot
SEARCH_WAYPOINT = np.array([0.0, 0.5, 0.0, 1.0], np.float32)


class ControllerLogic(Logic):
    outputs = {keys.WAYPOINTS: Waypoints}

    def __init__(
        self,
        cfg: ControllerConfig,
        model: WaypointNet | None = None,
        method: Method | None = None,
    ) -> None:
        """`model`: an already loaded network; `method`: an already built waypoint method
        (the evaluation's geodesic-expert bound), used instead of the configured one."""
        self.cfg = cfg
        torch.set_num_threads(cfg.threads)
        if method is None:
            method = NetworkMethod(model) if model is not None else REGISTRY[cfg.method](cfg)
        self.method = method
        log.info(
            "service=controller method=%s weights=%s",
            self.method.name,
            cfg.weights if isinstance(method, NetworkMethod) else "-",
        )
        self.selector = IntentSelector(
            selected=cfg.default_source, hold_planner=cfg.hold_planner_intent
        )
        self.holds = 0  # guidance without a plan answered with a hold
        self.searches = 0  # guidance whose heading was not measured yet: turned on the spot
        self.frame: CameraFrame | None = None
        self.inputs: dict[str, tuple[type[Message], str]] = {
            keys.GUIDANCE: (Guidance, "latest"),
            keys.INTENT_SELECT: (IntentSelect, "fifo"),
        }
        for source in cfg.sources:
            self.inputs[keys.intent(source)] = (Intent, "latest")
        if self.method.needs_frames:
            self.inputs[keys.FRAME] = (CameraFrame, "latest")

    def handle(self, key: str, msg: Message, now: float) -> list[tuple[str, Message]]:
        if key == keys.INTENT_SELECT:
            assert isinstance(msg, IntentSelect)
            keys.intent(msg.source)  # raises naming a malformed source name
            log.info(
                "service=controller intent_select=%s (was %s)", msg.source, self.selector.selected
            )
            self.selector.select(msg.source)
            return []
        if isinstance(msg, Intent):
            self.selector.offer(
                msg.source,
                msg.angle,
                msg.frame == "world",
                msg.stamp,
                msg.ttl_s,
                received=now,
                vector=msg.vector,
            )
            return []
        if isinstance(msg, CameraFrame):
            self.frame = msg
            return []
        assert isinstance(msg, Guidance)
        return [(keys.WAYPOINTS, self.waypoints(msg, now))]

    def waypoints(self, g: Guidance, now: float) -> Waypoints:
        if g.instances.shape != COSTMAP_SHAPE:
            raise Reject(
                "shape", f"guidance instances {g.instances.shape}, expected {COSTMAP_SHAPE}"
            )
        if self.method.uses_intent:
            planner_vec = (float(g.intent[0]), float(g.intent[1])) if g.intent_valid else None
            r = self.selector.resolve(now, g.pose[2], planner_vec)
            intent, source, fallback = r.vector, r.source, r.fallback
        else:  # baselines and ObjectReact weights: no intent is used, and the message says so
            intent, source, fallback = (0.0, 0.0), "none", False
        if g.plan_error:  # no map or goal: nothing to steer by, so the robot holds still
            self.holds += 1
            return Waypoints(
                **g.header(),
                waypoints=np.zeros((N_WAYPOINTS, 4), np.float32),
                intent=(0.0, 0.0),
                intent_source="none",
                method=self.method.name,
                pose=g.pose,
                hold=g.plan_error,
            )
        if self.method.uses_intent and not g.heading_known:
            # The heading is not measured yet, so the intent may point anywhere: turn on the
            # spot (a waypoint square to the left) until perception measures it.
            self.searches += 1
            return Waypoints(
                **g.header(),
                waypoints=np.tile(SEARCH_WAYPOINT, (N_WAYPOINTS, 1)),
                intent=intent,
                intent_source=source,
                fallback=fallback,
                method=self.method.name,
                pose=g.pose,
            )
        wp = np.asarray(self.method.waypoints(g, intent, self.frame), np.float32)
        return Waypoints(
            **g.header(),
            waypoints=wp,
            intent=intent,
            intent_source=source,
            fallback=fallback,
            method=self.method.name,
            pose=g.pose,
        )

    def stats_extra(self) -> dict:
        extra: dict = {
            "method": self.method.name,
            "selected_source": self.selector.selected,
            "fallbacks": self.selector.fallbacks,
            "intent_used": dict(self.selector.used),
            "holds": self.holds,
            "heading_searches": self.searches,
        }
        if isinstance(self.method, NetworkMethod):
            extra["costmap_ms_p50"] = (
                float(np.median(self.method.costmap_ms)) if self.method.costmap_ms else 0.0
            )
            extra["inference_ms_p50"] = (
                float(np.median(self.method.infer_ms)) if self.method.infer_ms else 0.0
            )
        return extra
