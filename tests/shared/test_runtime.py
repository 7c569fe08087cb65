"""Router + real service processes on loopback: flow, kill -9, restarts, SIGTERM, garbage."""

from __future__ import annotations

import signal
import time

import pytest

from shared import codec, keys
from shared.messages import IntentSelect, ServiceStats
from shared.procs import wait_until

ECHO = "tests.shared.echo_service"


def _echo(cluster, name, in_key, out_key, **extra):
    env = {"IR_ECHO_NAME": name, "IR_ECHO_IN_KEY": in_key, "IR_ECHO_OUT_KEY": out_key}
    return cluster.start(name, ECHO, env | extra)


def _flows(bus, chan, key, source, timeout=10.0) -> bool:
    """Publish until the echo chain answers (readiness is polled, not slept)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        bus.publish(key, IntentSelect(robot_id=bus.robot_id, source=source))
        msg = chan.recv(0.05)
        if msg is not None and msg.source == source:
            return True
    return False


def _alive(bus, name) -> bool:
    return keys.health(name) in bus.alive(keys.HEALTH_ALL, timeout=0.5)


def test_flow_kill_restart_and_router_restart(cluster):
    a = _echo(cluster, "echo_a", "test/a", "test/b")
    _echo(cluster, "echo_b", "test/b", "test/c")
    with cluster.bus() as bus:
        out = bus.channel("test/c", IntentSelect)
        assert _flows(bus, out, "test/a", "one"), cluster.logs()

        a.kill9()
        t0 = time.monotonic()
        wait_until(lambda: not _alive(bus, "echo_a"), 1.0, "echo_a liveliness to vanish")
        assert time.monotonic() - t0 < 1.0
        assert _alive(bus, "echo_b")
        assert _flows(bus, out, "test/b", "b-alone", timeout=3), "echo_b stopped with echo_a"

        a.start()
        assert _flows(bus, out, "test/a", "after-restart"), cluster.logs()

    cluster.router.kill9()
    cluster.start_router()
    with cluster.bus() as bus:  # both services must reconnect by themselves
        out = bus.channel("test/c", IntentSelect)
        assert _flows(bus, out, "test/a", "after-router", timeout=20), cluster.logs()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_exits_within_2s(cluster, sig):
    p = _echo(cluster, "echo_sig", "test/a", "test/b")
    with cluster.bus() as bus:
        wait_until(lambda: _alive(bus, "echo_sig"), 15, "echo_sig up")
        t0 = time.monotonic()
        p.signal(sig)
        p.p.wait(5)
        assert time.monotonic() - t0 < 2.0
        assert p.p.returncode == 0, p.log()
        assert "stopped" in p.log()


def test_garbage_publisher_is_counted_and_logged_once(cluster):
    # a misspelt setting is ignored by the config, and the service says so at start
    p = _echo(cluster, "echo_g", "test/a", "test/b", IR_ECHO_OUT_KYE="test/z")
    with cluster.bus() as bus:
        out = bus.channel("test/b", IntentSelect)
        stats = bus.channel(keys.stats("echo_g"), ServiceStats)
        assert _flows(bus, out, "test/a", "warm")
        for i in range(20):
            bus.put_raw("test/a", b"\x00\xffnot msgpack" + bytes([i]))
            # Bus.publish injects this robot's id; a foreign one arrives only as raw bytes
            bus.put_raw("test/a", codec.encode(IntentSelect(robot_id="someone-else", source="x")))
            bus.publish("test/a", IntentSelect(robot_id=bus.robot_id, source="reject-me"))
        assert _flows(bus, out, "test/a", "still-good")

        def rejected():
            s = stats.recv(0.2)
            r = s.rejected if s else {}
            return r if sum(r.values()) >= 60 else None

        r = wait_until(rejected, 10, "stats to show 60 rejections")
        assert r["msgpack"] == 20 and r["robot_id"] == 20 and r["bad_source"] == 20
    log = p.log()
    for kind in ("rejected=msgpack", "rejected=robot_id", "rejected=bad_source"):
        assert log.count(kind) == 1, f"{kind} logged {log.count(kind)} times"
    assert (
        "IR_ECHO_OUT_KYE names no setting of echo_g: ignored (did you mean IR_ECHO_OUT_KEY?)" in log
    )
    assert p.alive()
