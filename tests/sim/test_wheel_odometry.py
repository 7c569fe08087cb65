"""The simulated base's odometry (IR_SIM_ODOMETRY): none by default; when on, published on
base/odom before each frame, from the origin at the episode's start; exact at sigma 0 even
on a base that strays from its commands (where the commands integrated are not); drawn per
episode, the same on every run."""

import numpy as np
import pytest

from services.sim.config import SimServiceConfig
from services.sim.logic import SimLogic
from services.sim.odometry import WheelOdometry
from shared import keys
from shared.messages import Odometry, VelocityCommand
from shared.odometry import arc, relative


def drive(**cfg) -> list[list[tuple[str, object]]]:
    lg = SimLogic(SimServiceConfig(width=80, height=60, **cfg, scene_version=1))
    outs = [lg.tick(0.0)]
    for i in range(12):
        frame = dict(outs[-1])[keys.FRAME]
        cmd = VelocityCommand(robot_id="robot0", seq=frame.seq, v=0.3, w=0.4 * (-1) ** (i // 4))
        outs.append(lg.handle(keys.CMD, cmd, 0.1 * (i + 1)))
    return outs


def test_a_base_without_odometry_publishes_none():
    assert all(keys.ODOM not in dict(out) for out in drive())


def test_exact_odometry_measures_what_a_straying_base_drove():
    outs = drive(base_error=0.3, odometry=0.0)
    assert [k for k, _m in outs[0]] == [keys.ODOM, keys.FRAME, keys.SIM_TRUTH]
    start = dict(outs[0])[keys.SIM_TRUTH].pose
    for out in outs:
        odom, frame, truth = (dict(out)[k] for k in (keys.ODOM, keys.FRAME, keys.SIM_TRUTH))
        assert isinstance(odom, Odometry)
        assert (odom.seq, odom.stamp, odom.episode_id) == (frame.seq, frame.stamp, frame.episode_id)
        assert odom.pose == pytest.approx(relative(start, truth.pose), abs=1e-9)
    # the commands alone (0.3 m/s, +-0.4 rad/s) would have put it elsewhere
    commanded = (0.0, 0.0, 0.0)
    for i in range(12):
        commanded = arc(commanded, 0.3, 0.4 * (-1) ** (i // 4), 0.1)
    assert np.hypot(*np.subtract(commanded[:2], odom.pose[:2])) > 0.05


def test_odometry_errs_by_about_sigma_and_the_same_on_every_run():
    a, again = drive(odometry=0.05), drive(odometry=0.05)
    poses = [[dict(o)[keys.ODOM].pose for o in run] for run in (a, again)]
    assert poses[0] == poses[1]
    truth = [relative(dict(a[0])[keys.SIM_TRUTH].pose, dict(o)[keys.SIM_TRUTH].pose) for o in a]
    err = np.hypot(*(np.array(poses[0])[:, :2] - np.array(truth)[:, :2]).T)
    assert 0.0 < err[-1] < 0.1  # 0.36 m driven, about 5 % off
    draws = np.array(
        [(o.scale_v, o.scale_w) for o in (WheelOdometry(0.05, str(i)) for i in range(300))]
    )
    assert np.all((draws.std(axis=0) > 0.04) & (draws.std(axis=0) < 0.06))
    with pytest.raises(ValueError, match="sigma=0.9"):
        WheelOdometry(0.9)
    with pytest.raises(ValueError, match="odometry"):
        SimServiceConfig(odometry=-0.1)
