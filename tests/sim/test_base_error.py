"""The base's error against its commands: none by default, drawn per episode (the same on
every run), about sigma in size, never reversing a command; the sim logic drives it and
reports what the base did."""

import numpy as np
import pytest

from services.sim.base_error import BaseError
from services.sim.config import SimServiceConfig
from services.sim.logic import SimLogic
from shared import keys
from shared.messages import SimTruth, VelocityCommand


def test_no_error_drives_the_commands_exactly() -> None:
    b = BaseError(0.0, "100000-imitate-0")
    assert [b.apply(0.5, -0.3) for _ in range(3)] == [(0.5, -0.3)] * 3


def test_the_error_is_drawn_per_episode_and_the_same_on_every_run() -> None:
    a, again, other = (BaseError(0.05, e) for e in ("901-imitate-0", "901-imitate-0", "901-x"))
    assert (a.scale_v, a.scale_w, a.curvature) == (again.scale_v, again.scale_w, again.curvature)
    assert [a.apply(0.4, 0.2) for _ in range(5)] == [again.apply(0.4, 0.2) for _ in range(5)]
    assert a.scale_v != other.scale_v


def test_the_error_is_about_sigma_and_never_reverses_a_command() -> None:
    draws = np.array(
        [(b.scale_v, b.scale_w, b.curvature) for b in (BaseError(0.05, str(i)) for i in range(400))]
    )
    assert np.all(np.abs(draws.mean(axis=0)) < 0.01)
    assert np.all((draws.std(axis=0) > 0.04) & (draws.std(axis=0) < 0.06))
    wild = BaseError(0.5, "wild")
    for _ in range(200):
        v, w = wild.apply(0.5, 0.0)
        assert 0.0 <= v <= 1.0
        assert abs(w - wild.curvature * v) < 1e-12  # straight commands curve by its curvature
    with pytest.raises(ValueError, match="sigma=0.7"):
        BaseError(0.7)
    with pytest.raises(ValueError, match="base_error"):
        SimServiceConfig(base_error=-0.1)


def drive(base_error: float) -> tuple[np.ndarray, SimTruth]:
    lg = SimLogic(SimServiceConfig(width=80, height=60, base_error=base_error, scene_version=1))
    out = dict(lg.tick(0.0))
    for i in range(10):
        cmd = VelocityCommand(robot_id="robot0", seq=out[keys.FRAME].seq, v=0.3, w=0.1)
        out = dict(lg.handle(keys.CMD, cmd, 0.1 * (i + 1)))
    return np.array(out[keys.SIM_TRUTH].pose), out[keys.SIM_TRUTH]


def test_the_sim_drives_the_base_off_its_commands_and_says_what_it_drove() -> None:
    exact, t0 = drive(0.0)
    off, t1 = drive(0.1)
    again, _ = drive(0.1)
    assert (t0.v, t0.w) == (0.3, 0.1)
    assert (t1.v, t1.w) != (0.3, 0.1)  # the truth carries the motion the base made
    assert np.hypot(*(off[:2] - exact[:2])) > 0.005 or abs(off[2] - exact[2]) > 0.005
    np.testing.assert_array_equal(off, again)
