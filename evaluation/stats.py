"""Uncertainty of the benchmark's numbers: every metric is a mean over episodes of a
per-episode contribution, so one percentile bootstrap over episodes serves SR, SPL and SSPL,
and a comparison of two methods resamples episode pairs (the same episodes, both methods).

Pure numpy and seeded: the same rows give the same intervals on every run. Values are
fractions (0..1) like evaluation.metrics.Summary; the report turns them into points.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

# the one definition of l / max(p, l) and its input checks, so the two modules cannot drift
from evaluation.metrics import _efficiency

METRICS = ("sr", "spl", "sspl")
# resamples drawn per block: bounds the index matrix at ~4M entries however many episodes
_BLOCK_ENTRIES = 4_000_000
_SHOW_MISSING = 5


def contributions(rows: Sequence[dict]) -> dict[str, np.ndarray]:
    """Per-episode terms whose mean is the metric: success 0/1, spl_i = S_i l_i / max(p_i, l_i),
    sspl_i = clip(1 - d_T/d_0, 0, 1) l_i / max(p_i, l_i) (evaluation.metrics' definitions)."""
    if not rows:
        return {m: np.zeros(0) for m in METRICS}
    col = {
        k: np.asarray([float(r[k]) for r in rows], dtype=np.float64)
        for k in ("success", "shortest", "travelled", "initial_distance", "final_distance")
    }
    d_0 = col["initial_distance"]
    if np.any(d_0 <= 0):
        bad = [episode_label(r) for r, d in zip(rows, d_0, strict=True) if d <= 0]
        raise ValueError(f"initial_distance must be > 0; not so in {bad[:_SHOW_MISSING]}")
    eff = _efficiency(col["shortest"], col["travelled"])
    success = (col["success"] > 0.5).astype(np.float64)
    progress = np.clip(1.0 - col["final_distance"] / d_0, 0.0, 1.0)
    return {"sr": success, "spl": success * eff, "sspl": progress * eff}


def bootstrap_means(
    values: Sequence[float] | np.ndarray, n_resamples: int = 2000, seed: int = 0
) -> np.ndarray:
    """Means of `n_resamples` resamples (with replacement) of `values`, drawn as index
    matrices rather than one Python iteration per resample."""
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 1 or v.size == 0:
        raise ValueError(f"values must be a non-empty 1-D sequence, got shape {v.shape}")
    if n_resamples < 1:
        raise ValueError(f"n_resamples must be >= 1, got {n_resamples}")
    rng = np.random.default_rng(seed)
    block = max(1, _BLOCK_ENTRIES // v.size)
    # consecutive blocks draw the same indices one matrix would, so the block size does not
    # change the answer
    sizes = [min(block, n_resamples - start) for start in range(0, n_resamples, block)]
    return np.concatenate(
        [v[rng.integers(0, v.size, size=(k, v.size))].mean(axis=1) for k in sizes]
    )


def bootstrap_ci(
    values: Sequence[float] | np.ndarray,
    n_resamples: int = 2000,
    level: float = 0.95,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean over episodes."""
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    means = bootstrap_means(values, n_resamples, seed)
    tail = (1.0 - level) / 2.0
    lo, hi = np.quantile(means, [tail, 1.0 - tail])
    return float(lo), float(hi)


@dataclass(frozen=True)
class Estimate:
    """A metric's mean over `n` episodes with its bootstrap interval."""

    n: int
    mean: float
    low: float
    high: float


def estimate(
    rows: Sequence[dict], metric: str, n_resamples: int = 2000, level: float = 0.95, seed: int = 0
) -> Estimate | None:
    """Mean of `metric` over rows with its interval; None for no rows."""
    _check_metric(metric)
    values = contributions(rows)[metric]
    if values.size == 0:
        return None
    lo, hi = bootstrap_ci(values, n_resamples, level, seed)
    return Estimate(values.size, float(values.mean()), lo, hi)


def episode_identity(row: dict) -> tuple:
    """What makes two methods' rows the same episode: the bench key without the method. The
    recorded (signed) heading offset is the same for every method because the sign is drawn
    from the episode, not the method (evaluation.experiments.Job._rng)."""
    noise = row.get("noise_deg")
    return (
        row.get("experiment"),
        row.get("scene_seed"),
        row.get("task"),
        row.get("index", 0),
        float(row.get("heading_offset_deg") or 0.0),
        0.0 if noise is None else float(noise),
    )


def episode_label(row: dict) -> str:
    """The identity written like the bench key: experiment|seed|task|index|offset|noise."""
    exp, seed, task, index, offset, noise = episode_identity(row)
    return f"{exp}|{seed}|{task}|{index}|{offset:g}|{noise:g}"


@dataclass(frozen=True)
class PairedDifference:
    """mean(a - b) over `n` paired episodes with its bootstrap interval; `unpaired` counts
    episodes of either method left out (only with intersect=True)."""

    metric: str
    n: int
    mean: float
    low: float
    high: float
    unpaired: int = 0

    @property
    def excludes_zero(self) -> bool:
        return self.low > 0.0 or self.high < 0.0


def paired_difference(
    a_rows: Sequence[dict],
    b_rows: Sequence[dict],
    metric: str,
    *,
    intersect: bool = False,
    n_resamples: int = 2000,
    level: float = 0.95,
    seed: int = 0,
) -> PairedDifference:
    """Method a minus method b in `metric` over the same episodes, resampling episode pairs.

    Raises ValueError naming the episodes when the two episode sets differ (a comparison over
    different episodes mixes the methods' gap with the episodes' difficulty) unless
    `intersect`, which pairs what both have and counts the rest in `unpaired`."""
    _check_metric(metric)
    a, b = _by_identity(a_rows, "a"), _by_identity(b_rows, "b")
    only_a = [k for k in a if k not in b]
    only_b = [k for k in b if k not in a]
    if (only_a or only_b) and not intersect:
        raise ValueError(
            f"episode sets differ ({len(a)} vs {len(b)} episodes): "
            + "; ".join(
                f"{len(ks)} only in {side}: {', '.join(_label(a, b, k) for k in ks[:_SHOW_MISSING])}"
                + (", …" if len(ks) > _SHOW_MISSING else "")
                for side, ks in (("a", only_a), ("b", only_b))
                if ks
            )
            + " (pass intersect=True to compare the common episodes)"
        )
    common = [k for k in a if k in b]
    if not common:
        raise ValueError(f"no episode in common between a ({len(a)}) and b ({len(b)})")
    diff = (
        contributions([a[k] for k in common])[metric]
        - contributions([b[k] for k in common])[metric]
    )
    lo, hi = bootstrap_ci(diff, n_resamples, level, seed)
    return PairedDifference(
        metric, diff.size, float(diff.mean()), lo, hi, unpaired=len(only_a) + len(only_b)
    )


def _check_metric(metric: str) -> None:
    if metric not in METRICS:
        raise ValueError(f"unknown metric {metric!r}; choose from {METRICS}")


def _by_identity(rows: Iterable[dict], side: str) -> dict[tuple, dict]:
    out: dict[tuple, dict] = {}
    for r in rows:
        k = episode_identity(r)
        if k in out:
            # two rows of one method for one episode would be counted twice in the pairs
            raise ValueError(f"episode {episode_label(r)} appears twice in {side}")
        out[k] = r
    return out


def _label(a: dict[tuple, dict], b: dict[tuple, dict], key: tuple) -> str:
    return episode_label(a.get(key) or b[key])
