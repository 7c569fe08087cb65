"""Large payloads go out through this process's shared-memory pool and come back bit-exact;
a full or disabled pool falls back to plain bytes."""

from __future__ import annotations

import os
import subprocess
import sys
import threading

import numpy as np
import pytest
import zenoh

from shared import codec
from shared.bus import SHM_MIN_BYTES, ShmWriter, payload_bytes
from shared.messages import CameraFrame
from shared.procs import REPO


def test_small_payloads_stay_plain_bytes():
    w = ShmWriter(1 << 20)
    p = b"x" * (SHM_MIN_BYTES - 1)
    assert w.wrap(p) is p


def test_large_payload_lands_in_shared_memory_bit_exact():
    w = ShmWriter(1 << 20)
    p = np.random.default_rng(0).integers(0, 256, SHM_MIN_BYTES + 5, np.uint8).tobytes()
    chunk = w.wrap(p)
    assert isinstance(chunk, zenoh.shm.ZShmMut)
    z = zenoh.ZBytes(chunk)
    assert z.as_shm() is not None and payload_bytes(z) == p
    assert payload_bytes(zenoh.ZBytes(p)) == p  # the non-shared-memory path


def test_full_or_disabled_pool_falls_back_to_bytes():
    w = ShmWriter(3 * SHM_MIN_BYTES)
    p = bytes(2 * SHM_MIN_BYTES)
    held = w.wrap(p)  # a receiver still holds this chunk: no room for a second
    assert isinstance(held, zenoh.shm.ZShmMut)
    assert w.wrap(p) is p
    big = bytes(4 * SHM_MIN_BYTES)
    assert w.wrap(big) is big  # larger than the whole pool
    off = ShmWriter(0)
    assert off.wrap(p) is p


def test_large_frame_round_trips_through_router(cluster):
    shape = (256, 512)  # ~1 MB on the wire
    rng = np.random.default_rng(1)
    msg = CameraFrame(
        robot_id=cluster.robot_id,
        depth=rng.random(shape, np.float32),
        instances=rng.integers(0, 99, shape).astype(np.int32),
        intrinsics=(1.0, 2.0, 3.0, 4.0),
        seq=3,
    )
    got: list[CameraFrame] = []
    done = threading.Event()

    def on(_key: str, payload: bytes) -> None:
        got.append(codec.decode(payload, CameraFrame))
        done.set()

    with cluster.bus() as rx, cluster.bus() as tx:
        sub = rx.subscribe("test/big", on)
        for _ in range(200):  # until the route exists; polled, not slept
            tx.publish("test/big", msg)
            if done.wait(0.05):
                break
        sub.undeclare()
    assert got, "no frame arrived"
    out = got[0]
    assert out.seq == 3 and out.intrinsics == (1.0, 2.0, 3.0, 4.0)
    assert out.depth.tobytes() == msg.depth.tobytes()
    assert out.instances.tobytes() == msg.instances.tobytes()


def test_zenoh_buffers_still_need_a_copy_to_be_read():
    """Why `payload_bytes` copies and `ShmWriter` copies the encoded message once more: this
    binding's buffers expose no buffer protocol, and a chunk takes only bytes or bytearray.
    Should a zenoh upgrade make either call below succeed, decoding in place (no copy per
    receive) or encoding straight into the chunk becomes possible: revisit both then."""
    p = b"x" * SHM_MIN_BYTES
    writer = ShmWriter(1 << 20)
    chunk = writer.wrap(p)
    with pytest.raises(TypeError):
        chunk[0:4] = memoryview(b"abcd")  # an array's memory cannot be written without bytes
    with pytest.raises(TypeError):
        chunk[0:4] = np.arange(4, dtype=np.uint8)
    with pytest.raises(TypeError):
        memoryview(chunk)
    received = zenoh.ZBytes(chunk)
    for buffer in (received, received.as_shm(), zenoh.ZBytes(p)):
        with pytest.raises(TypeError):
            memoryview(buffer)


PUBLISH_THEN_EXIT = """
import time
from shared.bus import Bus
from shared.messages import CameraFrame
import numpy as np
msg = CameraFrame(depth=np.ones((40, 64), np.float32), instances=np.zeros((40, 64), np.int32),
                  intrinsics=(1.0, 1.0, 0.0, 0.0))
with Bus() as bus:
    for _ in range(100):
        bus.publish("test/mid", msg)
        time.sleep(0.01)
"""


def _shm_mappings() -> int:
    with open("/proc/self/maps") as f:
        return sum("/dev/shm" in line for line in f)


def test_a_restarted_sender_leaves_no_shared_memory_behind_in_its_receiver(cluster):
    """A receiver keeps each sender's zenoh shared-memory pool mapped for good, also after
    the sender exits: with zenoh's own pool for mid-size payloads on (its default), every
    restart of a service would cost each of its receivers 16 MB. Mid-size messages (20 KB,
    like the objects and guidance) now go over the socket and nothing stays mapped."""
    got: list[int] = []
    with cluster.bus() as rx:
        sub = rx.subscribe("test/mid", lambda _k, p: got.append(len(p)))
        before = _shm_mappings()
        for i in range(3):
            n = len(got)
            p = subprocess.run(
                [sys.executable, "-c", PUBLISH_THEN_EXIT],
                cwd=REPO,
                env={**os.environ, **cluster.env()},
                capture_output=True,
                text=True,
                timeout=60,
            )
            assert p.returncode == 0, p.stderr
            assert len(got) > n, f"sender {i} delivered nothing"
        after = _shm_mappings()
        sub.undeclare()
    assert SHM_MIN_BYTES > got[0] > 16 * 1024  # above zenoh's 3 KB, below the pool's
    assert after == before, f"{after - before} shared-memory mappings left by 3 exited senders"
