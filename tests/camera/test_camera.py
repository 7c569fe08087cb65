"""The camera service against a real router: an MJPG video file plus a 16-bit PNG depth
sequence become CameraFrames of the configured size at the configured rate; without depth
the frames carry zeros and the safety layer stops (no free space); SIGTERM exits cleanly."""

from __future__ import annotations

import signal

import cv2
import numpy as np
import pytest

from services.camera.config import CameraConfig
from services.camera.logic import CameraLogic
from services.safety.logic import SafetyLogic
from shared import keys
from shared.messages import CameraFrame, Waypoints
from shared.procs import wait_until

W, H, N = 64, 48, 12


def _video(tmp_path) -> str:
    path = str(tmp_path / "clip.avi")
    out = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (W * 2, H * 2))
    assert out.isOpened()
    for i in range(N):
        img = np.zeros((H * 2, W * 2, 3), np.uint8)
        img[:, :, 2] = 200  # red in BGR
        img[: 4 * (i + 1), :, 1] = 100
        out.write(img)
    out.release()
    return path


def _depth_dir(tmp_path):
    d = tmp_path / "depth"
    d.mkdir()
    for i in range(N):
        mm = np.full((H * 2, W * 2), 1000 + 100 * i, np.uint16)
        assert cv2.imwrite(str(d / f"{i:05d}.png"), mm)
    return d


def test_video_and_depth_sequence_arrive_as_frames_and_sigterm_stops(cluster, tmp_path):
    env = {
        "IR_CAMERA_SOURCE": _video(tmp_path),
        "IR_CAMERA_DEPTH_PATH": str(_depth_dir(tmp_path)),
        "IR_CAMERA_WIDTH": str(W),
        "IR_CAMERA_HEIGHT": str(H),
        "IR_CAMERA_RATE_HZ": "20",
    }
    got: list[CameraFrame] = []
    with cluster.bus() as bus:
        chan = bus.channel(keys.FRAME, CameraFrame, size=64)
        cam = cluster.start("camera", "services.camera", env)
        wait_until(
            lambda: (m := chan.try_recv()) is not None and not got.append(m) and len(got) >= 6,
            30,
            "frames",
        )
        f = got[-1]
        assert f.rgb.shape == (H, W, 3) and f.rgb.dtype == np.uint8
        assert f.depth.shape == (H, W) and f.depth.dtype == np.float32
        assert f.instances is None and f.pose is None  # no instances or poses files: no truth
        assert f.rgb[..., 0].mean() > 150 and f.rgb[..., 2].mean() < 50  # BGR -> RGB
        assert np.allclose(f.depth, 1.0 + 0.1 * f.seq, atol=1e-5)  # the aligned depth, metres
        assert f.robot_id == cluster.robot_id and f.intrinsics[2] == pytest.approx((W - 1) / 2)
        seqs = [m.seq for m in got]
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
        assert 0.03 < got[-1].stamp - got[-2].stamp < 0.1  # ~20 Hz
        cam.signal(signal.SIGTERM)
        cam.p.wait(10)
    assert cam.p.returncode == 0, cam.log()
    assert "service=camera stopped" in cam.log()


def test_no_depth_publishes_zeros_and_safety_sees_no_free_space(tmp_path):
    logic = CameraLogic(CameraConfig(source=_video(tmp_path), width=W, height=H))
    ((key, frame),) = logic.tick(100.0)
    assert key == keys.FRAME and frame.depth.shape == (H, W) and not frame.depth.any()
    assert logic.stats_extra()["depth"] == "none"
    frames = [logic.tick(100.0 + i) for i in range(N + 3)]
    assert sum(map(len, frames)) == N - 1 and logic.stats_extra()["ended"]  # file ended: quiet
    safety = SafetyLogic()
    safety.handle(keys.FRAME, frame.model_copy(update={"robot_id": ""}), 100.0)
    wp = np.zeros((10, 4), np.float32)
    wp[:, 0], wp[:, 2] = np.linspace(0.1, 1.0, 10), 1.0
    ((_, cmd),) = safety.handle(keys.WAYPOINTS, Waypoints(seq=0, stamp=100.0, waypoints=wp), 100.0)
    assert cmd.stopped and cmd.v == 0.0 and cmd.reason == "no_depth"
    ((_, stop),) = safety.tick(100.01)
    assert stop.reason == "no_depth"


def test_missing_video_is_counted_not_a_crash(tmp_path):
    from shared.service import Reject

    logic = CameraLogic(CameraConfig(source=str(tmp_path / "none.avi")))
    with pytest.raises(Reject, match="cannot open video file"):
        logic.tick(0.0)
    with pytest.raises(Reject, match="retry"):
        logic.tick(0.5)  # retried once a second, not every tick
