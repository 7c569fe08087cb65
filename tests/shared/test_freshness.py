"""Clock-safe freshness: stream staleness and intent lifetimes are judged on the receiver's
clock, so a sender whose clock is off by a constant neither freezes the robot (every message
stale) nor keeps old messages alive (every message fresh)."""

from __future__ import annotations

import pytest

from services.controller.intents import PLANNER, IntentSelector
from shared import clock, codec
from shared.freshness import Freshness
from shared.messages import IntentSelect
from shared.service import Logic, ServiceConfig, ServiceCore


def _stream(offset: float, n: int = 50, period: float = 0.1, latency: float = 0.004):
    """(stamp on the sender's clock, receive time on ours) of a steady 10 Hz stream."""
    for i in range(n):
        sent = 1000.0 + i * period
        yield sent + offset, sent + latency + 0.001 * (i % 3)


@pytest.mark.parametrize("offset", [-5.0, 0.0, 5.0, 3600.0])
def test_constant_clock_offset_cancels(offset):
    f = Freshness()
    ages = [f.age("k", stamp, rx) for stamp, rx in _stream(offset)]
    assert max(ages) < 0.01, ages


@pytest.mark.parametrize("offset", [-5.0, 5.0])
def test_a_late_delivery_is_stale_whatever_the_offset(offset):
    f = Freshness()
    for stamp, rx in _stream(offset):
        f.age("k", stamp, rx)
    # a message stamped 3 s before the last one, arriving now (a backlog after a stalled link)
    assert f.age("k", stamp - 3.0, rx + 0.05) == pytest.approx(3.05, abs=0.01)


def test_keys_are_independent_and_the_first_message_is_fresh():
    f = Freshness()
    assert f.age("a", 0.0, 100.0) == 0.0
    assert f.age("b", 99.0, 100.0) == 0.0
    assert f.age("a", 1.0, 101.0) == 0.0
    assert f.age("a", 1.0, 104.0) == pytest.approx(3.0)


def test_sender_clock_stepping_back_recovers_after_the_window():
    f = Freshness(window_s=2.0)
    for stamp, rx in _stream(0.0, n=20):
        f.age("k", stamp, rx)
    # the sender's clock steps back by 5 s: late by 5 s until the old minimum leaves the window
    assert f.age("k", stamp + 0.1 - 5.0, rx + 0.1) == pytest.approx(5.0, abs=0.01)
    ages = [f.age("k", stamp + 0.1 * i - 5.0, rx + 0.1 * i) for i in range(2, 40)]
    assert ages[-1] < 0.01 and ages[5] > 4.0


def test_window_must_be_positive():
    with pytest.raises(ValueError, match="window 0"):
        Freshness(window_s=0)


class _Sink(Logic):
    inputs = {"a": (IntentSelect, "latest")}

    def handle(self, key, msg, now):
        return [("out", msg)]


@pytest.mark.parametrize("offset", [-5.0, 5.0])
def test_core_accepts_a_skewed_sender_and_still_drops_late_messages(offset):
    cfg = ServiceConfig(max_age_s=2.0)
    core = ServiceCore("t", cfg, _Sink())
    robot = cfg.bus.robot_id
    for stamp, rx in _stream(offset):
        msg = IntentSelect(source="x", stamp=stamp, robot_id=robot)
        assert core.on_payload("a", codec.encode(msg), rx), (stamp, rx)
    old = IntentSelect(source="x", stamp=stamp - 2.5, robot_id=robot)
    assert not core.on_payload("a", codec.encode(old), rx + 0.01)
    assert core.counters.rejected == {"stale": 1}


def test_intent_lifetime_counts_from_receipt_not_from_the_senders_stamp():
    sel = IntentSelector(selected="operator")
    # the sender's clock is 100 s behind ours: by its stamp the intent died long ago
    sel.offer("operator", 0.5, False, stamp=900.0, ttl_s=2.0, received=1000.0)
    assert sel.resolve(1001.9, 0.0, None).source == "operator"
    assert sel.resolve(1002.1, 0.0, None).fallback
    # ... and 100 s ahead: by its stamp it would live on for 100 s
    sel.offer("operator", 0.5, False, stamp=1110.0, ttl_s=2.0, received=1010.0)
    assert sel.resolve(1011.9, 0.0, None).source == "operator"
    r = sel.resolve(1012.1, 0.0, None)
    assert r.fallback and r.source == "none"
    # the planner's held intent follows the same rule
    sel.select(PLANNER)
    sel.offer(PLANNER, 0.0, False, stamp=5.0, ttl_s=1.0, received=1013.0)
    assert sel.resolve(1013.5, 0.0, None).source == PLANNER
    assert sel.resolve(1014.5, 0.0, None).source == "none"


def test_clock_offset_moves_every_stamp_and_is_validated():
    try:
        base = clock.now()
        clock.set_offset(5.0)
        assert clock.offset() == 5.0
        assert IntentSelect(source="x").stamp - base == pytest.approx(5.0, abs=0.5)
        with pytest.raises(ValueError, match="clock offset nan"):
            clock.set_offset(float("nan"))
    finally:
        clock.set_offset(0.0)
    with pytest.raises(ValueError, match="clock_offset_s"):
        ServiceConfig(clock_offset_s=float("inf"))


def test_lock_step_evaluation_holds_no_planner_intent():
    """Lock-step runs must not depend on wall-clock timing: with the hold off, a frame whose
    guidance has no valid intent gets none, however recently the planner sent one."""
    from evaluation import methods
    from evaluation.stack import StackOptions, service_configs

    held = IntentSelector(hold_planner=False)
    held.offer(PLANNER, 0.3, False, stamp=1.0, ttl_s=5.0, received=10.0)
    assert held.resolve(10.1, 0.0, None).source == "none"
    assert held.resolve(10.1, 0.0, (1.0, 0.0)).source == PLANNER
    m = methods.get("intentreact")
    lock = service_configs(m, "map.irmap", 1, StackOptions())["controller"]
    live = service_configs(m, "map.irmap", 1, StackOptions(), lockstep=False)["controller"]
    assert (lock.hold_planner_intent, live.hold_planner_intent) == (False, True)
