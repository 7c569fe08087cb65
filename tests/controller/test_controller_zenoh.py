"""The controller as a real process over Zenoh: guidance in -> waypoints out; switching the
intent source changes the intent used within a frame or two (Zenoh does not order messages
across keys); a stale operator intent falls back to the planner's visibly (message and
stats)."""

from __future__ import annotations

import math
import time

import numpy as np
import torch

from services.controller.model import ModelConfig, WaypointNet, save_checkpoint
from shared import keys
from shared.messages import Guidance, Intent, IntentSelect, ServiceStats, Waypoints
from shared.procs import wait_until


def _checkpoint(path) -> None:
    torch.manual_seed(0)
    m = WaypointNet(ModelConfig(conditioning="film", width=8, blocks_per_stage=1, head_dim=64))
    with torch.no_grad():
        for p in m.parameters():
            p.add_(0.1 * torch.randn_like(p))
    save_checkpoint(path, m, {"source": "test"}, {})


def _guidance(robot_id: str, seq: int) -> Guidance:
    inst = np.zeros((60, 80), np.int32)
    inst[20:40, 10:30], inst[10:50, 50:70] = 11, 12
    return Guidance(
        robot_id=robot_id,
        seq=seq,
        stamp=time.time(),
        instances=inst,
        instance_ids=[11, 12],
        distances=[3.0, 7.0],
        outlier=1000.0,
        intent=(0.0, 1.0),
        intent_valid=True,
        remaining=4.0,
    )


def _answer(bus, chan, seq: int, timeout: float = 10.0) -> Waypoints:
    """Publish guidance `seq` (again, until answered) and return the waypoints derived from it."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        bus.publish(keys.GUIDANCE, _guidance(bus.robot_id, seq))
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            w = chan.recv(0.05)
            if w is not None and w.seq == seq:
                return w
    raise TimeoutError(f"no waypoints for guidance seq={seq}")


def _operator(bus, ttl: float) -> None:
    bus.publish(
        keys.intent("operator"),
        Intent(
            robot_id=bus.robot_id, source="operator", angle=math.pi, ttl_s=ttl, stamp=time.time()
        ),
    )


def test_guidance_in_waypoints_out_select_and_stale_fallback(cluster, tmp_path):
    ck = tmp_path / "film.pt"
    _checkpoint(ck)
    ctrl = cluster.start(
        "controller",
        "services.controller",
        {
            "IR_CONTROLLER_WEIGHTS": str(ck),
            "IR_CONTROLLER_THREADS": "1",
            "IR_CONTROLLER_STATS_PERIOD_S": "0.2",
        },
    )
    with cluster.bus() as bus:
        chan = bus.channel(keys.WAYPOINTS, Waypoints, size=8)
        stats = bus.channel(keys.stats("controller"), ServiceStats, size=4)
        first = _answer(bus, chan, 1, timeout=60)  # process start + torch import
        assert (
            first.waypoints.shape == (10, 4)
            and first.intent_source == "planner"
            and not first.fallback
        )
        assert first.intent == (0.0, 1.0) and first.method == "intentreact"

        # declare both keys first: the first put on a fresh key may overtake nothing or be overtaken
        _operator(bus, ttl=30.0)
        bus.publish(keys.INTENT_SELECT, IntentSelect(robot_id=bus.robot_id, source="planner"))
        assert _answer(bus, chan, 2).intent_source == "planner"

        bus.publish(keys.INTENT_SELECT, IntentSelect(robot_id=bus.robot_id, source="operator"))
        # Zenoh orders messages per key, not across keys, and subscriber callbacks of two keys
        # may run on different threads: the frame right after the switch may still overtake
        # it (seen once in CI on a loaded machine). The switch must land within 3 frames.
        for seq in (3, 4, 5):
            w = _answer(bus, chan, seq)
            if w.intent_source == "operator":
                break
        assert (w.intent_source, w.fallback) == ("operator", False), ctrl.log()
        w = _answer(bus, chan, 6)
        assert (w.intent_source, w.fallback) == ("operator", False)  # and it stays
        np.testing.assert_allclose(w.intent, (-1.0, 0.0), atol=1e-9)
        assert not np.allclose(w.waypoints, first.waypoints)

        _operator(bus, ttl=0.3)  # expires 0.3 s after its stamp
        seq = 10

        def fell_back():
            nonlocal seq
            seq += 1
            w = _answer(bus, chan, seq)
            return w if w.fallback else None

        stale = wait_until(fell_back, 10, "fallback after the operator intent expired", step=0.05)
        assert stale.intent_source == "planner" and stale.intent == (0.0, 1.0)
        s = wait_until(
            lambda: (m := stats.recv(0.3)) is not None and m.extra.get("fallbacks", 0) >= 1 and m,
            10,
            "controller stats with fallbacks",
        )
        assert s.extra["selected_source"] == "operator" and s.extra["intent_used"]["operator"] >= 1
    assert ctrl.alive()
