"""Golden answers for evaluation.stats: per-episode contributions, the bootstrap interval and
the paired difference over the same episodes (identity, refusal, intersection, speed)."""

from __future__ import annotations

import random
import time

import numpy as np
import pytest

from evaluation import stats
from evaluation.metrics import summarize
from evaluation.stats import (
    bootstrap_ci,
    bootstrap_means,
    contributions,
    episode_label,
    estimate,
    paired_difference,
)


def ep(
    seed: int,
    ok: bool,
    method: str = "intentreact",
    ell: float = 10.0,
    p: float = 10.0,
    d0: float = 10.0,
    dt: float | None = None,
    **extra,
) -> dict:
    """One bench row; the episode is scene `seed`, main Imitate, index 0 unless overridden."""
    return {
        "experiment": "main",
        "method": method,
        "scene_seed": seed,
        "task": "imitate",
        "index": 0,
        "success": ok,
        "steps": 100,
        "shortest": ell,
        "travelled": p,
        "initial_distance": d0,
        "final_distance": (0.0 if ok else d0) if dt is None else dt,
        "heading_offset_deg": 0.0,
        "noise_deg": 0.0,
        **extra,
    }


def random_rows(n: int, method: str, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    return [
        ep(
            100000 + i,
            bool(rng.random() < 0.5),
            method,
            ell=10.0,
            p=float(rng.uniform(10, 20)),
            dt=float(rng.uniform(0, 10)),
        )
        for i in range(n)
    ]


def test_contributions_golden_and_match_metrics():
    rows = [
        ep(1, True, ell=10, p=12.5),  # efficiency 0.8
        ep(2, True, ell=8, p=8, d0=8),  # 1.0
        ep(3, False, ell=10, p=20, dt=5),  # progress 0.5, efficiency 0.5
        ep(4, False, ell=10, p=5, dt=15),  # went backwards: progress clipped to 0
    ]
    c = contributions(rows)
    np.testing.assert_allclose(c["sr"], [1, 1, 0, 0])
    np.testing.assert_allclose(c["spl"], [0.8, 1, 0, 0])
    np.testing.assert_allclose(c["sspl"], [0.8, 1, 0.25, 0])
    s = summarize(
        *([r[k] for r in rows] for k in ("success", "shortest", "travelled")),
        final_dist=[r["final_distance"] for r in rows],
        initial_dist=[r["initial_distance"] for r in rows],
        steps=[r["steps"] for r in rows],
    )
    assert (c["sr"].mean(), c["spl"].mean(), c["sspl"].mean()) == pytest.approx(
        (s.sr, s.spl, s.sspl)
    )
    with pytest.raises(ValueError, match=r"main\|9\|imitate"):
        contributions([ep(9, True, d0=0.0)])


def test_bootstrap_constant_is_degenerate_and_two_points_span():
    assert bootstrap_ci([0.25] * 40) == (0.25, 0.25)
    # means of resamples of [0, 1] are 0, 1/2, 1 with mass 1/4, 1/2, 1/4: both tails > 2.5%
    assert bootstrap_ci([0.0, 1.0]) == (0.0, 1.0)


def test_bootstrap_width_matches_standard_error():
    # Bernoulli 1/2 over 36 episodes: the mean's standard error is 0.5 / 6, 95% ~ +-0.163
    values = np.array([0.0, 1.0] * 18)
    means = bootstrap_means(values, 4000, seed=1)
    assert means.std() == pytest.approx(0.5 / 6, rel=0.08)
    # resample means are k/36 with k ~ Binomial(36, 1/2): P(k <= 12) = 3.3%, P(k <= 11) = 1.4%
    # put the 2.5% quantile at 12/36; P(k <= 13) = 6.6% puts the 5% quantile at 13/36
    assert bootstrap_ci(values, 4000, seed=1) == pytest.approx((12 / 36, 24 / 36))
    assert bootstrap_ci(values, 4000, level=0.90, seed=1) == pytest.approx((13 / 36, 23 / 36))


def test_bootstrap_contains_mean_and_is_seeded():
    values = contributions(random_rows(50, "a", 3))["spl"]
    lo, hi = bootstrap_ci(values)
    assert lo < values.mean() < hi
    assert bootstrap_ci(values, seed=7) == bootstrap_ci(values, seed=7)
    assert bootstrap_ci(values, seed=7) != bootstrap_ci(values, seed=8)
    e = estimate(random_rows(50, "a", 3), "spl")
    assert e is not None and (e.n, e.mean, e.low, e.high) == (50, values.mean(), lo, hi)
    assert estimate([], "sr") is None


def test_bootstrap_blocks_draw_the_same_resamples(monkeypatch):
    values = np.arange(10.0)
    whole = bootstrap_means(values, 2000, seed=0)
    monkeypatch.setattr(stats, "_BLOCK_ENTRIES", 7 * 10)  # 7 resamples per block, the last partial
    np.testing.assert_array_equal(bootstrap_means(values, 2000, seed=0), whole)


def test_bootstrap_rejects_bad_input():
    with pytest.raises(ValueError, match="shape"):
        bootstrap_ci([])
    with pytest.raises(ValueError, match="level must be in"):
        bootstrap_ci([1.0], level=95)
    with pytest.raises(ValueError, match="n_resamples must be >= 1, got 0"):
        bootstrap_means([1.0], 0)


def test_identical_methods_differ_by_exactly_zero():
    a = random_rows(30, "intentreact", 5)
    b = [{**r, "method": "objectreact"} for r in a]
    for metric in stats.METRICS:
        d = paired_difference(a, b, metric)
        assert (d.n, d.mean, d.low, d.high, d.unpaired) == (30, 0.0, 0.0, 0.0, 0)
        assert not d.excludes_zero


def test_success_everywhere_against_failure_everywhere():
    n = 12
    a = [ep(100000 + i, True) for i in range(n)]
    b = [ep(100000 + i, False, "robohop") for i in range(n)]
    for metric in ("sr", "spl", "sspl"):
        d = paired_difference(a, b, metric)
        assert (d.n, d.mean, d.low, d.high) == (n, 1.0, 1.0, 1.0)  # 100 points, degenerate
        assert d.excludes_zero
    assert paired_difference(b, a, "sr").mean == -1.0


def test_pairs_by_episode_identity_not_by_order():
    a = random_rows(40, "intentreact", 11)
    b = random_rows(40, "tango", 12)
    d = paired_difference(a, b, "spl")
    shuffled = b[:]
    random.Random(0).shuffle(shuffled)
    assert paired_difference(a, shuffled, "spl") == d
    expect = contributions(a)["spl"] - contributions(b)["spl"]
    assert d.mean == pytest.approx(expect.mean())
    assert d.low < d.mean < d.high


def test_pairing_narrows_the_interval():
    # b fails 4 of a's successes and matches it elsewhere: the per-episode differences vary
    # far less than either method's own successes do
    a = [ep(100000 + i, i % 2 == 0) for i in range(40)]
    b = [{**r, "method": "tango", "success": r["success"] and i >= 8} for i, r in enumerate(a)]
    d = paired_difference(a, b, "sr")
    e = estimate(a, "sr")
    assert d.mean == pytest.approx(0.1) and d.excludes_zero
    assert e is not None and (d.high - d.low) < 0.7 * (e.high - e.low)


def test_mismatched_episodes_are_named():
    a = [ep(100000 + i, True) for i in range(10)]
    b = [ep(100000 + i, False, "tango") for i in range(2, 12)]
    with pytest.raises(ValueError) as err:
        paired_difference(a, b, "sr")
    msg = str(err.value)
    assert "10 vs 10 episodes" in msg
    assert "2 only in a: main|100000|imitate|0|0|0, main|100001|imitate|0|0|0" in msg
    assert "2 only in b: main|100010|imitate|0|0|0, main|100011|imitate|0|0|0" in msg
    assert "intersect=True" in msg
    d = paired_difference(a, b, "sr", intersect=True)
    assert (d.n, d.unpaired, d.mean) == (8, 4, 1.0)


def test_mismatch_message_lists_only_the_first_few():
    a = [ep(100000 + i, True) for i in range(20)]
    with pytest.raises(ValueError, match=r"20 only in a: (main\|\d+\|imitate\|0\|0\|0, ){4}\S+, …"):
        paired_difference(a, [ep(5, True)], "sr")


def test_identity_fields():
    base = ep(100000, True, heading_offset_deg=180.0)
    assert episode_label(base) == "main|100000|imitate|0|180|0"
    # the signed Opposite offset, the noise alpha, the episode index and the experiment all
    # make another episode
    for change in (
        {"heading_offset_deg": -180.0},
        {"noise_deg": 10.0},
        {"index": 1},
        {"experiment": "opposite"},
        {"task": "reverse"},
    ):
        with pytest.raises(ValueError, match="episode sets differ"):
            paired_difference([base], [{**base, **change}], "sr")
    # rows without noise_deg (EpisodeResult.row() alone) are the alpha-0 episode
    base = ep(100000, True)
    no_noise = {k: v for k, v in base.items() if k != "noise_deg"}
    assert paired_difference([base], [no_noise], "sr").n == 1


def test_refuses_duplicates_unknown_metric_and_nothing_in_common():
    a = [ep(1, True), ep(1, False)]
    with pytest.raises(ValueError, match=r"main\|1\|imitate\|0\|0\|0 appears twice in a"):
        paired_difference(a, [ep(1, True)], "sr")
    with pytest.raises(ValueError, match="unknown metric 'SPL'"):
        paired_difference([ep(1, True)], [ep(1, True)], "SPL")
    with pytest.raises(ValueError, match="no episode in common"):
        paired_difference([ep(1, True)], [ep(2, True)], "sr", intersect=True)


def test_bootstrap_is_vectorised_fast():
    values = contributions(random_rows(108, "a", 2))["spl"]
    bootstrap_ci(values)  # first call pays numpy's warm-up
    t0 = time.perf_counter()
    for _ in range(5):
        bootstrap_ci(values, n_resamples=2000)
    assert (time.perf_counter() - t0) / 5 < 0.2
