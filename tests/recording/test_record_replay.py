"""Recorder and replay against a real router: a recorder process killed with SIGTERM leaves a
finished MCAP holding the payloads byte for byte (undecodable ones under "unknown"); a
time-compressed 10 minutes at 10 Hz replays and re-records with no message lost."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from recording.info import info, render
from recording.payload import peek, rewrite
from recording.record import McapSink, Recorder, RecordStats
from recording.replay import read
from shared import codec, keys
from shared.messages import CameraFrame, Intent
from shared.procs import wait_until


def _frame(seq: int) -> CameraFrame:
    return CameraFrame(
        seq=seq,
        stamp=100.0 + seq,
        depth=np.full((24, 32), 1.5, np.float32),
        instances=np.full((24, 32), 10 + seq % 5, np.int32),
        intrinsics=(20.0, 20.0, 16.0, 12.0),
    )


def test_payload_header_rewrite_keeps_the_arrays():
    f = _frame(7)
    f.robot_id = "a"
    raw = codec.encode(f)
    h = peek(raw)
    assert (h.schema, h.version, h.seq, h.robot_id) == ("CameraFrame", "1.1", 7, "a")
    out = codec.decode(rewrite(raw, robot_id="b", stamp=5.0))
    assert (out.robot_id, out.stamp, out.seq) == ("b", 5.0, 7)
    np.testing.assert_array_equal(out.instances, f.instances)
    assert peek(b"\x01\x02").schema == "unknown" and rewrite(b"junk!", robot_id="x") == b"junk!"


def test_sigterm_leaves_a_finished_file_with_the_exact_payloads(cluster, tmp_path):
    out = tmp_path / "run.mcap"
    rec = subprocess.Popen(
        [sys.executable, "-m", "recording", "record", "-o", str(out)],
        env={**__import__("os").environ, **cluster.env()},
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert "recording" in rec.stdout.readline()  # printed once subscribed
        sent: dict[int, bytes] = {}
        with cluster.bus() as bus:
            time.sleep(0.3)  # the subscription reaches the router
            for i in range(50):
                sent[i] = bus.publish(keys.FRAME, _frame(i))
                bus.put_raw("debug/raw", b"\xc1not msgpack")
                time.sleep(0.01)
            time.sleep(0.3)
        rec.send_signal(signal.SIGTERM)
        rest, _ = rec.communicate(timeout=15)
    finally:
        if rec.poll() is None:
            rec.kill()
    assert rec.returncode == 0, rest
    assert "dropped=0" in rest, rest
    with open(out, "rb") as f:
        reader = make_reader(f)
        got = {}
        for schema, channel, msg in reader.iter_messages():
            got.setdefault(channel.metadata["suffix"], []).append((schema, channel, msg))
    frames = got[keys.FRAME]
    assert len(frames) == 50
    schema, channel, _ = frames[0]
    assert schema.name == "CameraFrame"
    assert channel.topic == keys.full(cluster.robot_id, keys.FRAME)
    assert (
        channel.metadata["schema"] == "CameraFrame" and channel.metadata["schema_version"] == "1.1"
    )
    for _s, _c, msg in frames:
        assert msg.data == sent[msg.sequence]  # the bytes as sent
        assert msg.publish_time == int(peek(msg.data).sent * 1e9) <= msg.log_time
    assert [c.metadata["schema"] for _s, c, _m in got["debug/raw"]] == ["unknown"] * 50
    summary = info(out)
    assert summary.messages == 100 and summary.recorder["dropped"] == "0"
    text = render(summary)
    assert "CameraFrame" in text and "unknown" in text and "50" in text


def test_ten_minutes_at_10hz_replay_and_rerecord_lose_nothing(cluster, tmp_path):
    """6000 frames and 600 intents spread over 600 s of log time, replayed at rate 100 (6 s)
    by a replay process while an in-process recorder records what arrives."""
    src = tmp_path / "src.mcap"
    sink, stats = McapSink(src, cluster.robot_id, "zstd"), RecordStats()
    t0 = time.time_ns()
    small = codec.encode(_frame(0))
    for i in range(6000):
        sink.write(keys.FRAME, small, t0 + i * 100_000_000, stats)
        if i % 10 == 0:
            intent = Intent(robot_id=cluster.robot_id, seq=i, source="operator", angle=0.1)
            sink.write(keys.intent("operator"), codec.encode(intent), t0 + i * 100_000_000, stats)
    sink.finish({})
    assert abs(info(src).duration_s - 599.9) < 1e-6
    again = tmp_path / "again.mcap"
    with cluster.bus() as bus:
        recorder = Recorder(bus, again).start()
        time.sleep(0.3)
        t = time.monotonic()
        r = subprocess.run(
            [sys.executable, "-m", "recording", "replay", str(src), "--rate", "100"],
            env={**__import__("os").environ, **cluster.env()},
            capture_output=True,
            text=True,
            timeout=60,
        )
        took = time.monotonic() - t
        assert r.returncode == 0, r.stdout + r.stderr
        wait_until(lambda: recorder.stats.received >= 6600, 10, "the replay to arrive")
        time.sleep(0.2)
        rs = recorder.stop()
    assert 5.9 < took < 20, took
    assert sum(rs.dropped.values()) == 0
    counts = {c.topic: c.count for c in info(again).channels}
    assert counts == {
        keys.full(cluster.robot_id, keys.FRAME): 6000,
        keys.full(cluster.robot_id, keys.intent("operator")): 600,
    }
    # same robot id: bytes unchanged, order kept per channel
    assert all(m.payload == small for m in read(again, [keys.FRAME]))


def test_recorder_drops_and_counts_when_the_writer_is_behind(cluster, tmp_path):
    with cluster.bus() as bus:
        rec = Recorder(bus, tmp_path / "q.mcap", max_queue=4)
        gate = threading.Event()
        write = rec.sink.write
        rec.sink.write = lambda *a: (gate.wait(), write(*a))  # a stalled disk
        rec.start()
        time.sleep(0.3)
        for i in range(200):
            bus.publish(keys.FRAME, _frame(i))
        wait_until(lambda: rec.stats.received >= 200, 10, "samples")
        gate.set()
        st = rec.stop()
    assert st.received == 200 and st.written + sum(st.dropped.values()) == 200
    assert st.dropped[keys.FRAME] > 150 and st.max_queued <= 4
    assert info(tmp_path / "q.mcap").recorder["dropped"] == str(sum(st.dropped.values()))


def test_missing_or_unfinished_file_is_a_clear_error(tmp_path):
    import pytest

    from recording.info import RecordingError

    bad = Path(tmp_path / "bad.mcap")
    bad.write_bytes(b"nope")
    with pytest.raises(RecordingError, match="bad.mcap"):
        info(bad)
