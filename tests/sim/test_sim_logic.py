"""Sim service logic without Zenoh: lock-step seq discipline, realtime stop-on-timeout."""

import numpy as np
import pytest

from services.sim.config import SimServiceConfig
from services.sim.logic import SimLogic
from shared import keys
from shared.messages import CameraFrame, SimReset, SimTruth, VelocityCommand
from shared.service import Reject


def logic(**kw) -> SimLogic:
    return SimLogic(SimServiceConfig(width=80, height=60, **kw, scene_version=1))


def frame_of(out) -> tuple[CameraFrame, SimTruth]:
    d = dict(out)
    return d[keys.FRAME], d[keys.SIM_TRUTH]


def test_lockstep_steps_once_per_command_and_rejects_stale() -> None:
    lg = logic()
    f, t = frame_of(lg.tick(0.0))
    assert f.depth.shape == (60, 80) and t.step == 0 and t.geodesic_to_goal >= 5.0
    f1, t1 = frame_of(
        lg.handle(keys.CMD, VelocityCommand(robot_id="robot0", seq=f.seq, v=0.4, w=0.0), 0.1)
    )
    assert f1.seq == f.seq + 1 and t1.step == 1
    assert np.hypot(f1.pose[0] - f.pose[0], f1.pose[1] - f.pose[1]) > 0.01
    with pytest.raises(Reject, match="stale_cmd"):
        lg.handle(keys.CMD, VelocityCommand(robot_id="robot0", seq=f.seq, v=0.4, w=0.0), 0.2)
    assert lg.tick(0.3) == []  # nothing to re-send yet
    assert frame_of(lg.tick(5.0))[0].seq == f1.seq  # lost frame re-sent, same seq


def test_reset_is_deterministic() -> None:
    a, b = logic(), logic()
    fa, _ = frame_of(
        a.handle(keys.SIM_RESET, SimReset(robot_id="robot0", scene_seed=2, task="reverse"), 0.0)
    )
    fb, _ = frame_of(
        b.handle(keys.SIM_RESET, SimReset(robot_id="robot0", scene_seed=2, task="reverse"), 9.0)
    )
    assert (
        np.array_equal(fa.depth, fb.depth) and fa.pose == fb.pose and fa.episode_id == "2-reverse-0"
    )


def test_realtime_stops_without_commands() -> None:
    lg = logic(mode="realtime", camera_hz=10.0, cmd_timeout_s=0.3)
    start = lg.sim.pose.copy()
    lg.handle(keys.CMD, VelocityCommand(robot_id="robot0", seq=0, v=0.0, w=0.5), 0.0)
    lg.tick(0.1)
    turned = lg.sim.pose.copy()
    assert abs(turned[2] - start[2]) > 0.02
    lg.tick(1.0)  # the command is 1 s old: the base stops within this tick
    before = lg.sim.pose.copy()
    for now in (1.1, 1.2, 1.3):
        lg.tick(now)
    assert np.allclose(lg.sim.pose, before, atol=1e-4)
    assert lg.step == 5


def test_realtime_base_stops_when_safety_is_lost_and_reports_what_it_drove() -> None:
    lg = logic(mode="realtime", camera_hz=10.0)
    assert lg.watch == ("safety",) and logic().watch == ()
    lg.handle(keys.CMD, VelocityCommand(robot_id="robot0", seq=0, v=0.3, w=0.1), 0.0)
    _, t = frame_of(lg.tick(0.1))
    assert (t.v, t.w) == (0.3, 0.1)
    assert lg.on_health("safety", False, 0.12) == []
    _, t = frame_of(lg.tick(0.15))  # the command is only 0.15 s old, but its sender is gone
    assert (t.v, t.w) == (0.0, 0.0)
    lg.handle(keys.CMD, VelocityCommand(robot_id="robot0", seq=1, v=0.3, w=0.0), 0.2)
    assert frame_of(lg.tick(0.25))[1].v == 0.3
    # the default timeout stops the base at the first 10 Hz tick after 0.2 s: within 0.3 s
    assert frame_of(lg.tick(0.35))[1].v == 0.3
    assert frame_of(lg.tick(0.45))[1].v == 0.0


def test_reset_with_heading_offset_turns_the_start_and_reports_latency() -> None:
    lg = logic()
    _, t0 = frame_of(lg.handle(keys.SIM_RESET, SimReset(scene_seed=3, task="imitate"), 0.0))
    f, t = frame_of(
        lg.handle(
            keys.SIM_RESET, SimReset(scene_seed=3, task="imitate", heading_offset_deg=180), 0.0
        )
    )
    assert t.pose[:2] == t0.pose[:2]
    assert abs(abs(np.angle(np.exp(1j * (t.pose[2] - t0.pose[2])))) - np.pi) < 1e-9
    assert t.shortest > 0 and t.initial_distance >= 5.0 and t.travelled == 0.0
    lg.handle(keys.CMD, VelocityCommand(seq=f.seq, stamp=10.0, v=0.3, w=0.0), 10.04)
    assert lg.stats_extra()["loop_latency_ms_p50"] == pytest.approx(40.0, abs=1e-6)


def test_lockstep_ignores_commands_before_its_first_frame() -> None:
    # a safety watchdog stop (seq 0) racing the first SimReset must not step the world
    lg = logic(wait_for_reset=True)
    assert lg.tick(5.0) == []
    with pytest.raises(Reject, match="no_frame"):
        lg.handle(keys.CMD, VelocityCommand(seq=lg.seq, v=0.0, w=0.0, stopped=True), 5.1)
    assert lg.step == 0
    f, t = frame_of(lg.handle(keys.SIM_RESET, SimReset(scene_seed=0, task="imitate"), 6.0))
    assert t.step == 0 and f.stamp == 0.0  # lock-step frames carry simulated time
