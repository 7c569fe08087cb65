"""The compared methods: which controller, which weights, whether the safety service refines
waypoints on the BEV. A small registry, not an if/elif factory."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from services.controller.config import WEIGHTS_DIR
from services.sim.expert import expert_labels, goal_field
from services.sim.geodesic import Geodesic
from shared.messages import CameraFrame, Guidance

WEIGHTS = WEIGHTS_DIR


@dataclass(frozen=True)
class Method:
    name: str
    controller: str  # "network" | "robohop" | "tango" | "expert" (an evaluation bound)
    weights: str | None = None  # file under weights/
    refine: bool = False  # feasibility-aware waypoint refinement (paper §III-D)
    intent: bool = False  # its waypoints read the planner's intent (and carry it to safety)

    @property
    def weights_path(self) -> Path | None:
        return self.weights_for(1)

    def weights_for(self, scene_version: int) -> Path | None:
        """The weights trained on scenes of this generator version (weights_dir)."""
        return weights_dir(scene_version) / self.weights if self.weights else None


def weights_dir(scene_version: int) -> Path:
    """weights/ holds the version-1 weights; each later version its own weights/v<N>/."""
    return WEIGHTS if scene_version == 1 else WEIGHTS / f"v{scene_version}"


METHODS: dict[str, Method] = {
    m.name: m
    for m in [
        # main comparison (paper Table I)
        Method("robohop", "robohop"),
        Method("tango", "tango"),
        Method("objectreact", "network", "objectreact.pt"),
        Method("intentreact", "network", "intentreact.pt", refine=True, intent=True),
        # ablations (paper Table III): base, +intent, +BEV, both (= intentreact)
        Method("base", "network", "objectreact.pt"),
        Method("+intent", "network", "intentreact.pt", intent=True),
        Method("+bev", "network", "objectreact.pt", refine=True),
        # intent design variants, all with BEV refinement like the full method
        Method("sign", "network", "intentreact_sign.pt", refine=True, intent=True),
        Method("concat", "network", "intentreact_concat.pt", refine=True, intent=True),
        Method("+dist", "network", "intentreact_dist.pt", refine=True, intent=True),
        # TANGO kept off the walls: its waypoints refined on the BEV, with the spin escape
        # (which heads for the most open direction: TANGO carries no intent)
        Method("tango+bev", "tango", refine=True),
        # a bound, not a method: the geodesic expert's waypoints from the true pose (what the
        # networks are trained to imitate), executed as they are or through the safety layer
        Method("expert", "expert", intent=True),
        Method("expert+bev", "expert", refine=True, intent=True),
    ]
}


class ExpertController:
    """The controller's waypoint method for the `expert` bound: the training labels' geodesic
    expert at the pose the frame reports (the simulator's true pose in GT perception). It
    reads the simulator's geodesic distance field, which no robot has; evaluation only. The
    planner's intent is passed on (the safety layer's escape heads along it)."""

    name, uses_intent, needs_frames = "expert", True, False

    def __init__(self, geo: Geodesic, goal_object: int) -> None:
        self.geo = geo
        self.field = goal_field(geo, goal_object)

    def waypoints(
        self, g: Guidance, intent: tuple[float, float], frame: CameraFrame | None
    ) -> np.ndarray:
        return expert_labels(self.geo, self.field, np.asarray(g.pose, np.float64))


def get(name: str) -> Method:
    try:
        return METHODS[name]
    except KeyError:
        raise ValueError(f"unknown method {name!r}; choose from {', '.join(METHODS)}") from None
