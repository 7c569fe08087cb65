"""The free-path fallback of the refinement: beside a doorway every straight direction near
the waypoint is blocked, and the path through the opening is found; where no free cell
brings the robot nearer, there is none, and the turn on the spot stays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.safety.config import SafetyConfig
from services.safety.local_path import PathParams, path_toward
from services.safety.logic import SafetyLogic
from services.safety.refine import RefineParams, refine_waypoint
from services.safety.synthetic import Box, default_intrinsics, render_depth
from shared.bev import INFLATED, OBSTACLE, BevBuilder

INTR = default_intrinsics()
# a wall 0.5 m ahead across the whole view, with a 0.9 m opening at y 0.3..1.2 (up to
# 67 deg left: the floor just before it, beside the robot, is out of the camera's view)
DOORWAY = [Box(0.5, 0.6, -5.0, 0.3), Box(0.5, 0.6, 1.2, 5.0)]


def bev_of(boxes: list[Box]):
    return BevBuilder().build(render_depth(boxes, intrinsics=INTR), INTR, 0.4)


@pytest.mark.parametrize("waypoint", [(2.0, -0.5), (2.0, 0.0)])
def test_beside_a_doorway_the_path_goes_through_the_opening(waypoint) -> None:
    bev = bev_of(DOORWAY)
    # the paper's refinement finds no straight way and turns on the spot
    assert refine_waypoint(bev, waypoint).reason == "turn_in_place"
    found = path_toward(bev, math.atan2(waypoint[1], waypoint[0]))
    assert found is not None and found.gain > 0.5
    path = found.path
    # it crosses the wall's line inside the opening, kept clear of both jambs
    crossing = path[(path[:, 0] >= 0.5) & (path[:, 0] <= 0.6)]
    assert len(crossing) and np.all((crossing[:, 1] > 0.3 + 0.18) & (crossing[:, 1] < 1.2 - 0.18))
    # and never enters a cell within the safety margin of a seen obstacle
    r, c, inside = bev.spec.to_cell(path[1:, 0], path[1:, 1])
    assert inside.all() and not np.isin(bev.state[r, c], (INFLATED, OBSTACLE)).any()
    # lengths along it grow from 0 by cell steps
    assert found.along[0] == 0.0 and np.all(np.diff(found.along) > 0)
    for mode in ("stuck", "blocked"):
        res = refine_waypoint(bev, waypoint, RefineParams(path_fallback=mode))
        assert res.reason == "path" and res.refined and not res.stopped
        assert res.waypoint[1] > 0.0  # toward the opening, not the wall ahead-right
        # the point to steer at is straight in sight: its own segment is free as seen
        assert math.hypot(*res.waypoint) <= RefineParams().lookahead + 1e-9


def test_enclosed_robot_has_no_path_and_keeps_turning() -> None:
    box = [
        Box(0.6, 0.7, -1, 1),
        Box(-0.7, -0.6, -1, 1),
        Box(-1, 1, 0.6, 0.7),
        Box(-1, 1, -0.7, -0.6),
    ]
    # the walls behind and beside the robot are out of view: remembered, as the memory does
    seen = [(x, y) for x in np.arange(-0.7, 0.71, 0.05) for y in (-0.65, 0.65)]
    seen += [(x, y) for y in np.arange(-0.7, 0.71, 0.05) for x in (-0.65, 0.65)]
    bev = BevBuilder().build(
        render_depth(box, intrinsics=INTR), INTR, 0.4, remembered_xy=np.array(seen)
    )
    assert path_toward(bev, 0.0) is None
    plain = refine_waypoint(bev, (2.0, 0.0))
    assert refine_waypoint(bev, (2.0, 0.0), RefineParams(path_fallback="stuck")) == plain


def test_free_and_pulled_back_waypoints_are_never_replanned() -> None:
    wp = (1.7342917, -0.1234567)
    for mode in ("stuck", "blocked"):
        p = RefineParams(path_fallback=mode)
        res = refine_waypoint(bev_of([]), wp, p)
        assert res.waypoint == wp and res.reason == "free"
        assert refine_waypoint(bev_of([Box(1.0, 1.3, -5, 5)]), (2.0, 0.0), p).reason == (
            "pulled_back"
        )


def test_min_gain_bounds_what_counts_as_a_way_round() -> None:
    bev = bev_of(DOORWAY)
    assert path_toward(bev, 0.0, PathParams(min_gain=10.0)) is None
    with pytest.raises(ValueError, match="theta=nan"):
        path_toward(bev, float("nan"))


def test_config_names_the_fallback_and_rejects_an_unknown_one(monkeypatch) -> None:
    for name in ("IR_SAFETY_PATH_FALLBACK", "IR_SAFETY_PATH_TOWARD"):
        monkeypatch.delenv(name, raising=False)
    # by default the fallback is tried before the side search, toward the intent
    default = SafetyConfig()
    assert (default.path_fallback, default.path_toward) == ("blocked", "intent")
    assert SafetyLogic(default).refine_params.path_fallback == "blocked"
    monkeypatch.setenv("IR_SAFETY_PATH_FALLBACK", "off")  # the paper's refinement alone
    monkeypatch.setenv("IR_SAFETY_PATH_REACH", "2.5")
    logic = SafetyLogic(SafetyConfig())
    assert logic.refine_params.path_fallback == "off"
    assert logic.refine_params.path.reach == 2.5
    monkeypatch.setenv("IR_SAFETY_PATH_FALLBACK", "sometimes")
    with pytest.raises(ValueError, match="path_fallback"):
        SafetyConfig()


def test_the_path_may_head_for_the_intent_instead_of_the_waypoint(monkeypatch) -> None:
    bev = bev_of(DOORWAY)
    p = RefineParams(path_fallback="blocked")
    # the waypoint asks straight ahead into the wall, the intent points at the opening side:
    # both find the opening, and heading for the intent never turns away from it
    along_wp = refine_waypoint(bev, (2.0, 0.0), p)
    along_intent = refine_waypoint(bev, (2.0, 0.0), p, toward=math.radians(60))
    assert along_wp.reason == along_intent.reason == "path"
    assert along_intent.waypoint[1] > 0.0
    # where it cannot gain anything toward the intent (straight behind, unseen), no path
    behind = refine_waypoint(bev, (2.0, 0.0), p, toward=math.pi)
    assert behind.reason != "path"
    # the service passes the message's intent only when so configured, and only a valid one
    from shared.messages import Waypoints

    wp = Waypoints(robot_id="r", seq=1, stamp=0.0, waypoints=np.zeros((1, 4), np.float32))
    monkeypatch.setenv("IR_SAFETY_PATH_TOWARD", "intent")
    logic = SafetyLogic(SafetyConfig())
    assert logic._toward(wp.model_copy(update={"intent": (0.0, 1.0)})) == pytest.approx(math.pi / 2)
    assert logic._toward(wp.model_copy(update={"intent": (0.0, 0.0)})) is None  # no intent used
    monkeypatch.setenv("IR_SAFETY_PATH_TOWARD", "waypoint")
    assert SafetyLogic(SafetyConfig())._toward(wp.model_copy(update={"intent": (0.0, 1.0)})) is None
