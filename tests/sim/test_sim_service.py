"""The sim service as a real process in lock-step mode, driven by a test client over Zenoh."""

import numpy as np

from shared import keys
from shared.messages import CameraFrame, ServiceStats, SimReset, SimTruth, VelocityCommand
from shared.procs import wait_until


def test_lockstep_over_zenoh(cluster) -> None:
    cluster.start(
        "sim",
        "services.sim",
        {"IR_SIM_WIDTH": "160", "IR_SIM_HEIGHT": "120", "IR_SIM_RESEND_S": "30"},
    )
    with cluster.bus() as bus:
        frames = bus.channel(keys.FRAME, CameraFrame, size=8)
        truths = bus.channel(keys.SIM_TRUTH, SimTruth, size=8)
        stats = bus.channel(keys.stats("sim"), ServiceStats)
        wait_until(lambda: bus.alive(keys.health("sim")), 30, "sim liveliness token")

        def reset_answered():
            bus.publish(
                keys.SIM_RESET, SimReset(robot_id=bus.robot_id, scene_seed=1, task="imitate")
            )
            return frames.recv(1.0)

        frame = wait_until(reset_answered, 30, "first frame after SimReset")
        assert frame.depth.shape == (120, 160) and frame.episode_id == "1-imitate-0"
        # a repeated reset may also have been answered: continue from the newest frame
        while (later := frames.recv(0.5)) is not None:
            frame = later
        truth = truths.recv(2.0)
        while (later_truth := truths.recv(0.2)) is not None:
            truth = later_truth
        assert truth.step == 0 and truth.seq == frame.seq
        poses = [frame.pose]
        for _ in range(5):
            bus.publish(
                keys.CMD, VelocityCommand(robot_id=bus.robot_id, seq=frame.seq, v=0.5, w=0.2)
            )
            nxt = frames.recv(5.0)
            assert nxt is not None and nxt.seq == frame.seq + 1
            truth = truths.recv(2.0)
            assert truth.seq == nxt.seq and truth.pose == nxt.pose
            frame = nxt
            poses.append(frame.pose)
        assert truth.step == 5
        moved = np.hypot(*(np.array(poses[-1][:2]) - np.array(poses[0][:2])))
        assert 0.15 < moved < 0.3  # 5 x 0.1 s at 0.5 m/s, minus the speed-up
        # a command for an old frame is rejected, not executed
        bus.publish(
            keys.CMD, VelocityCommand(robot_id=bus.robot_id, seq=frame.seq - 3, v=0.5, w=0.0)
        )
        assert frames.recv(0.5) is None
        s = wait_until(
            lambda: (m := stats.recv(0.5)) and m.rejected.get("stale_cmd") and m,
            10,
            "stale_cmd in stats",
        )
        assert s.extra["step"] == 5
