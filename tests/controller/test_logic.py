"""Controller logic by plain calls: intent selection, fallback, world-frame intents, output."""

import math

import numpy as np
import pytest
import torch

from services.controller.config import ControllerConfig
from services.controller.logic import ControllerLogic
from services.controller.model import ModelConfig, WaypointNet, load_checkpoint
from shared import keys
from shared.messages import Guidance, Intent, IntentSelect, Waypoints
from shared.service import Reject

T0 = 1000.0


def trained_like_film() -> WaypointNet:
    torch.manual_seed(0)
    m = WaypointNet(ModelConfig(conditioning="film", width=8, blocks_per_stage=1, head_dim=64))
    with torch.no_grad():  # non-identity FiLM so different intents give different waypoints
        for p in m.parameters():
            p.add_(0.1 * torch.randn_like(p))
    return m


def guidance(seq: int, stamp: float, intent=(1.0, 0.0), valid=True, yaw=0.0) -> Guidance:
    inst = np.zeros((60, 80), np.int32)
    inst[20:40, 10:30], inst[10:50, 50:70] = 11, 12
    return Guidance(
        seq=seq,
        stamp=stamp,
        instances=inst,
        instance_ids=[11, 12],
        distances=[3.0, 7.0],
        outlier=1e3,
        intent=intent,
        intent_valid=valid,
        remaining=5.0,
        pose=(0.0, 0.0, yaw),
    )


def run(logic: ControllerLogic, g: Guidance) -> Waypoints:
    [(key, msg)] = logic.handle(keys.GUIDANCE, g, g.stamp + 0.01)
    assert key == keys.WAYPOINTS and isinstance(msg, Waypoints)
    return msg


@pytest.fixture
def logic() -> ControllerLogic:
    return ControllerLogic(ControllerConfig(), model=trained_like_film())


def test_subscribes_guidance_every_source_and_select(logic):
    assert (
        logic.inputs[keys.GUIDANCE][1] == "latest" and logic.inputs[keys.INTENT_SELECT][1] == "fifo"
    )
    assert {keys.intent(s) for s in ("planner", "goal", "operator")} <= set(logic.inputs)


def test_planner_intent_by_default_and_header_carried(logic):
    w = run(logic, guidance(7, T0, intent=(0.0, 1.0)))
    assert (w.seq, w.stamp, w.intent, w.intent_source, w.fallback) == (
        7,
        T0,
        (0.0, 1.0),
        "planner",
        False,
    )
    assert w.waypoints.shape == (10, 4) and w.waypoints.dtype == np.float32


def test_switching_source_changes_intent_within_one_frame(logic):
    logic.handle(
        keys.intent("operator"), Intent(source="operator", angle=math.pi, ttl_s=5.0, stamp=T0), T0
    )
    a = run(logic, guidance(1, T0))
    logic.handle(keys.INTENT_SELECT, IntentSelect(source="operator", stamp=T0), T0)
    b = run(logic, guidance(2, T0 + 0.1))
    assert a.intent_source == "planner" and b.intent_source == "operator" and not b.fallback
    np.testing.assert_allclose(b.intent, (-1.0, 0.0), atol=1e-12)
    assert not np.allclose(a.waypoints, b.waypoints)  # the network did see the new intent


def test_stale_operator_intent_falls_back_to_planner_visibly(logic):
    logic.handle(keys.INTENT_SELECT, IntentSelect(source="operator", stamp=T0), T0)
    logic.handle(
        keys.intent("operator"), Intent(source="operator", angle=1.0, ttl_s=0.5, stamp=T0), T0
    )
    fresh = run(logic, guidance(1, T0 + 0.2))
    stale = run(logic, guidance(2, T0 + 0.6, intent=(0.0, -1.0)))
    assert (fresh.intent_source, fresh.fallback) == ("operator", False)
    assert (stale.intent_source, stale.fallback, stale.intent) == ("planner", True, (0.0, -1.0))
    assert logic.stats_extra()["fallbacks"] == 1


def test_never_received_source_falls_back(logic):
    logic.handle(keys.INTENT_SELECT, IntentSelect(source="goal", stamp=T0), T0)
    w = run(logic, guidance(1, T0))
    assert (w.intent_source, w.fallback) == ("planner", True)


def test_world_frame_intent_is_rotated_into_the_robot_frame(logic):
    logic.handle(keys.INTENT_SELECT, IntentSelect(source="goal", stamp=T0), T0)
    logic.handle(
        keys.intent("goal"),
        Intent(source="goal", angle=math.pi / 2, frame="world", ttl_s=5, stamp=T0),
        T0,
    )
    w = run(logic, guidance(1, T0, yaw=math.pi / 2))
    np.testing.assert_allclose(w.intent, (1.0, 0.0), atol=1e-12)


def test_invalid_planner_intent_and_select_none_give_no_intent(logic):
    w = run(logic, guidance(1, T0, valid=False))
    assert (w.intent, w.intent_source) == ((0.0, 0.0), "none")
    logic.handle(keys.INTENT_SELECT, IntentSelect(source="none", stamp=T0), T0)
    w = run(logic, guidance(2, T0))
    assert (w.intent, w.intent_source, w.fallback) == ((0.0, 0.0), "none", False)


def test_older_intent_does_not_replace_newer(logic):
    logic.handle(keys.INTENT_SELECT, IntentSelect(source="operator", stamp=T0), T0)
    logic.handle(
        keys.intent("operator"), Intent(source="operator", angle=0.5, ttl_s=5, stamp=T0 + 1), T0 + 1
    )
    logic.handle(
        keys.intent("operator"), Intent(source="operator", angle=2.5, ttl_s=5, stamp=T0), T0 + 1
    )
    w = run(logic, guidance(1, T0 + 1))
    np.testing.assert_allclose(w.intent, (math.cos(0.5), math.sin(0.5)))


def test_wrong_costmap_size_is_rejected(logic):
    g = guidance(1, T0)
    g.instances = np.zeros((30, 40), np.int32)
    with pytest.raises(Reject, match=r"\(30, 40\)"):
        logic.handle(keys.GUIDANCE, g, T0)


def test_baseline_weights_report_no_intent():
    base = WaypointNet(ModelConfig(conditioning="none", width=8, blocks_per_stage=1, head_dim=64))
    w = run(ControllerLogic(ControllerConfig(), model=base), guidance(1, T0, intent=(0.0, 1.0)))
    assert (w.method, w.intent_source, w.intent) == ("objectreact", "none", (0.0, 0.0))


def test_robohop_method_needs_no_weights_and_uses_no_intent():
    logic = ControllerLogic(ControllerConfig(method="robohop", weights="/nonexistent.pt"))
    w = run(logic, guidance(1, T0, intent=(0.0, 1.0)))
    assert (w.method, w.intent_source, w.waypoints.shape) == ("robohop", "none", (10, 4))
    # the nearer instance (d=3) is left of centre: RoboHop steers left
    assert w.waypoints[-1, 1] > 0


def test_tango_subscribes_frames():
    logic = ControllerLogic(ControllerConfig(method="tango"))
    assert keys.FRAME in logic.inputs
    w = run(logic, guidance(1, T0))  # no frame yet: TANGO falls back to RoboHop
    assert w.method == "tango" and w.waypoints.shape == (10, 4)


def test_missing_weights_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.pt"):
        ControllerLogic(ControllerConfig(weights=tmp_path / "nope.pt"))


def test_an_unmeasured_heading_turns_an_intent_method_on_the_spot(logic):
    from services.controller.logic import SEARCH_WAYPOINT

    g = guidance(1, T0)
    g.heading_known = False
    wp = run(logic, g)
    assert (wp.waypoints == SEARCH_WAYPOINT).all() and wp.waypoints[-1, 0] == 0.0
    assert logic.stats_extra()["heading_searches"] == 1
    g.heading_known = True
    assert not (run(logic, g).waypoints == SEARCH_WAYPOINT).all()
    # a method that steers without the intent does not need the heading
    plain = ControllerLogic(ControllerConfig(method="robohop"))
    g.heading_known = False
    assert not (run(plain, g).waypoints == SEARCH_WAYPOINT).all()


def test_the_default_weights_are_the_shipped_version_2_network(monkeypatch):
    monkeypatch.delenv("IR_CONTROLLER_WEIGHTS", raising=False)
    w = ControllerConfig().weights
    assert w.parent.name == "v2" and w.name == "intentreact.pt" and w.is_file()
    assert load_checkpoint(w).config.conditioning != "none"  # the intent-conditioned net
