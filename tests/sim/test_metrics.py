"""Golden numbers for SR / SPL / Soft-SPL / steps."""

import math

import pytest

from evaluation.metrics import mean_steps_of_successes, soft_spl, spl, success_rate, summarize

SUCCESS = [True, True, False, True]
SHORTEST = [10.0, 5.0, 8.0, 6.0]
TRAVELLED = [12.5, 5.0, 3.0, 4.0]  # last: travelled < shortest (oracle stop at 1 m) -> ratio 1
FINAL = [0.0, 0.5, 6.0, 0.8]
INITIAL = [10.0, 5.0, 8.0, 6.0]
STEPS = [120, 40, 300, 50]


def test_sr() -> None:
    assert success_rate(SUCCESS) == pytest.approx(0.75)


def test_spl_golden() -> None:
    # (0.8 + 1.0 + 0 + 1.0) / 4
    assert spl(SUCCESS, SHORTEST, TRAVELLED) == pytest.approx(0.7)


def test_spl_catches_inverted_ratio() -> None:
    # The inverted ratio max(p, l)/l clipped at 1 -> 1 for every success: "SPL" == SR.
    inverted = (
        sum(
            s * min(1.0, max(p, ell) / ell)
            for s, ell, p in zip(SUCCESS, SHORTEST, TRAVELLED, strict=True)
        )
        / 4
    )
    assert inverted == pytest.approx(success_rate(SUCCESS))
    assert spl(SUCCESS, SHORTEST, TRAVELLED) < inverted - 0.04


def test_soft_spl_golden() -> None:
    # progress: 1, 0.9, 0.25, 1-0.8/6; efficiency: 0.8, 1, 1, 1
    expected = (1.0 * 0.8 + 0.9 + 0.25 + (1 - 0.8 / 6)) / 4
    assert soft_spl(FINAL, INITIAL, SHORTEST, TRAVELLED) == pytest.approx(expected)
    assert expected == pytest.approx(0.7041666666)


def test_soft_spl_clips_progress_when_moving_away() -> None:
    assert soft_spl([12.0], [8.0], [8.0], [20.0]) == 0.0


def test_mean_steps_of_successes() -> None:
    assert mean_steps_of_successes(SUCCESS, STEPS) == pytest.approx(70.0)
    assert math.isnan(mean_steps_of_successes([False], [300]))


def test_summary_and_validation() -> None:
    s = summarize(SUCCESS, SHORTEST, TRAVELLED, FINAL, INITIAL, STEPS)
    assert (s.n, s.sr, s.spl) == (4, 0.75, pytest.approx(0.7))
    with pytest.raises(ValueError, match="shortest"):
        spl([True], [0.0], [1.0])
