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


def test_inbox_wakes_a_waiting_taker_and_then_waits_again():
    import threading

    box = Inbox()
    t0 = time.monotonic()
    assert box.take(0.1) == [] and time.monotonic() - t0 >= 0.09  # nothing: it waited
    threading.Timer(0.05, lambda: box.put("frame", b"x", "latest")).start()
    t0 = time.monotonic()
    ev = box.take(5.0)
    assert [e.payload for e in ev] == [b"x"] and time.monotonic() - t0 < 2.0
    # answered: the next take waits for its timeout again instead of returning at once
    t0 = time.monotonic()
    assert box.take(0.1) == [] and time.monotonic() - t0 >= 0.09
    # something that arrived before the take is returned without waiting, and leaves no
    # stale wake-up behind
    box.put("ctl", b"a", "fifo")
    box.put("ctl", b"b", "fifo")
    assert [e.payload for e in box.take(5.0)] == [b"a", b"b"]
    t0 = time.monotonic()
    assert box.take(0.1) == [] and time.monotonic() - t0 >= 0.09
    threading.Timer(0.05, box.wake).start()
    t0 = time.monotonic()
    assert box.take(5.0) == [] and time.monotonic() - t0 < 2.0  # a wake ends the wait


def test_a_wake_from_a_signal_handler_inside_take_neither_hangs_nor_raises():
    """A SIGINT handler runs on the taker's thread, between any two of take's steps: inside
    its critical section (the lock is already held), or after it cleared the ring but before
    it re-held the bell. Neither may deadlock, raise, or lose the wake."""
    import threading

    box = Inbox()
    done = threading.Event()

    def inside_critical_section():
        with box._lock:  # as take holds it
            box.wake()
        done.set()

    t = threading.Thread(target=inside_critical_section, daemon=True)
    t.start()
    t.join(2.0)
    assert done.is_set(), "wake() deadlocked on the inbox's own lock"
    box.take(0.0)

    box.put("frame", b"x", "latest")
    box._rung = False  # take's next step would re-hold the bell ...
    box.wake()  # ... but the handler runs first: must not raise
    box._bell.acquire(False)
    t0 = time.monotonic()
    assert [e.payload for e in box.take(5.0)] == [b"x"] and time.monotonic() - t0 < 1.0
