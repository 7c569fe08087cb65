"""The odometry calibration learns a base's turn gain and curvature from yaw fixes."""

import math

import numpy as np
import pytest

from services.perception.estimated.odometry import OdometryCalibration
from shared.geometry import wrap_angle


def _drive(cal, gain, curvature, steps, fix_every, rng, fix_noise=0.003):
    """A base that turns by (1 + gain) of its command plus curvature per metre; fixes of its
    true yaw (with noise) every `fix_every` steps. Returns the worst error of the carried yaw."""
    true = carried = 0.0
    worst = 0.0
    for k in range(steps):
        w, v = rng.uniform(-0.6, 0.6), rng.uniform(0.0, 0.3)
        turned, moved = w * 0.1, v * 0.1
        true += turned * (1 + gain) + curvature * moved
        carried += cal.turn(turned, moved)
        worst = max(worst, abs(wrap_angle(carried - true)))
        if k % fix_every == 0:
            carried = true + rng.normal(0.0, fix_noise)
            cal.fix(carried)
    return worst


def test_it_learns_the_gain_and_curvature_of_a_base_that_strays():
    rng = np.random.default_rng(0)
    cal = OdometryCalibration()
    _drive(cal, 0.15, -0.12, 400, 2, rng)
    assert cal.gain == pytest.approx(0.15, abs=0.03)
    assert cal.curvature == pytest.approx(-0.12, abs=0.04)
    assert cal.stretches > 150 and cal.rejected == 0
    # calibrated, a long stretch without fixes drifts far less than the raw commands
    raw = _drive(OdometryCalibration(prior=1e9), 0.15, -0.12, 60, 1000, np.random.default_rng(1))
    fitted = _drive(cal, 0.15, -0.12, 60, 1000, np.random.default_rng(1))
    assert fitted < 0.3 * raw


def test_an_exact_base_stays_exact_and_a_wrong_fix_is_no_evidence():
    rng = np.random.default_rng(2)
    cal = OdometryCalibration()
    _drive(cal, 0.0, 0.0, 200, 2, rng)
    assert abs(cal.gain) < 0.02 and abs(cal.curvature) < 0.03
    gain = cal.gain
    cal.turn(0.1, 0.03)
    cal.fix(cal._last + 0.1 + math.radians(40))  # a fix that is wrong
    assert cal.rejected == 1 and cal.gain == gain
    assert cal.turn(0.2, 0.0) == pytest.approx(0.2 * (1 + gain))


def test_before_any_fix_it_is_the_commands_and_a_bad_prior_is_refused():
    cal = OdometryCalibration()
    assert cal.turn(0.3, 0.1) == 0.3
    cal.fix(1.0)  # the first fix: nothing to learn from yet
    assert cal.stretches == 0
    with pytest.raises(ValueError, match="prior=0"):
        OdometryCalibration(prior=0)


def test_a_long_turn_on_the_spot_is_evidence_however_far_it_drifted():
    """A full turn on the spot by a base that turns 15 % more than told drifts 54 degrees:
    that is what the model explains, not a wrong fix."""
    cal = OdometryCalibration()
    cal.fix(0.0)
    for _ in range(63):
        cal.turn(0.1, 0.0)
    cal.fix(wrap_angle(6.3 * 1.15))
    assert cal.stretches == 1 and cal.gain == pytest.approx(0.15, abs=0.01)
