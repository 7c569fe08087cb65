"""ServiceCore and Inbox without Zenoh: stale, robot id, logic errors, latest-wins."""

from __future__ import annotations

import time

from shared import codec
from shared.messages import Goal, IntentSelect
from shared.service import Inbox, Logic, Reject, ServiceConfig, ServiceCore


class EchoOrFail(Logic):
    outputs = {"out": Goal}
    inputs = {"a": (IntentSelect, "latest"), "g": (Goal, "fifo")}

    def handle(self, key, msg, now):
        if key == "g" and msg.object_id < 0:
            raise Reject("bad_goal", str(msg.object_id))
        if key == "g" and msg.object_id == 0:
            raise RuntimeError("boom")
        return [("out", msg)]


def _wire(msg):
    """As the sender's runtime would: its robot id injected unless the test set another."""
    msg.robot_id = msg.robot_id or ServiceConfig().bus.robot_id
    return codec.encode(msg)


def test_core_rejects_and_survives():
    core = ServiceCore("t", ServiceConfig(), EchoOrFail())
    now = time.time()
    assert core.on_payload("a", _wire(IntentSelect(source="x")), now)
    assert not core.on_payload("a", _wire(IntentSelect(source="x", stamp=now - 10)), now)
    assert not core.on_payload("a", _wire(IntentSelect(source="x", robot_id="r9")), now)
    assert not core.on_payload("a", _wire(Goal(object_id=1)), now)  # wrong schema
    assert not core.on_payload("zz", b"", now)
    assert not core.on_payload("a", codec.encode(IntentSelect(source="x")), now)  # no robot id
    assert not core.on_payload("g", _wire(Goal(object_id=-1)), now)
    assert not core.on_payload("g", _wire(Goal(object_id=0)), now)
    # fifo inputs are control messages: never stale by stamp
    assert core.on_payload("g", _wire(Goal(object_id=3, stamp=now - 100)), now)
    assert core.counters.rejected == {
        "stale": 1,
        "robot_id": 2,  # a foreign id and a missing one
        "schema": 1,
        "unknown_key": 1,
        "bad_goal": 1,
        "error": 1,
    }
    st = core.stats(now)
    assert st.received == 9 and st.rejected["error"] == 1


def test_inbox_latest_wins_and_fifo_keeps_order():
    box = Inbox()
    for i in range(5):
        box.put("frame", bytes([i]), "latest")
        box.put("ctl", bytes([i]), "fifo")
    ev = box.take(0.0)
    assert [e.payload for e in ev if e.key == "ctl"] == [bytes([i]) for i in range(5)]
    assert [e.payload for e in ev if e.key == "frame"] == [bytes([4])]
    assert box.dropped == 4
