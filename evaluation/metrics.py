"""Benchmark metrics exactly as the paper defines them (docs/architecture.md, Metrics) (pure functions over per-episode arrays).

SPL  = (1/N) sum S_i * l_i / max(p_i, l_i)
SSPL = (1/N) sum clip(1 - d_T/d_0, 0, 1) * l_i / max(p_i, l_i)
l = shortest geodesic path length, p = path travelled, d_T / d_0 = final / initial geodesic
distance to the goal. (The public ObjectReact script inverts the ratio, so its "SPL" equals
SR; tests/sim/test_metrics.py catches that mistake.)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


def _arr(x: Sequence[float] | np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1 or a.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D sequence, got shape {a.shape}")
    return a


def success_rate(success: Sequence[bool]) -> float:
    return float(np.mean(_arr(success, "success") > 0.5))


def _efficiency(shortest: np.ndarray, travelled: np.ndarray) -> np.ndarray:
    if np.any(shortest <= 0) or np.any(travelled < 0):
        raise ValueError("shortest path lengths must be > 0 and travelled lengths >= 0")
    return shortest / np.maximum(travelled, shortest)


def spl(success: Sequence[bool], shortest: Sequence[float], travelled: Sequence[float]) -> float:
    s, ell, p = (
        _arr(success, "success") > 0.5,
        _arr(shortest, "shortest"),
        _arr(travelled, "travelled"),
    )
    return float(np.mean(s * _efficiency(ell, p)))


def soft_spl(
    final_dist: Sequence[float],
    initial_dist: Sequence[float],
    shortest: Sequence[float],
    travelled: Sequence[float],
) -> float:
    d_t, d_0 = _arr(final_dist, "final_dist"), _arr(initial_dist, "initial_dist")
    if np.any(d_0 <= 0):
        raise ValueError("initial geodesic distances must be > 0 (episodes start >= 5 m away)")
    progress = np.clip(1.0 - d_t / d_0, 0.0, 1.0)
    return float(
        np.mean(progress * _efficiency(_arr(shortest, "shortest"), _arr(travelled, "travelled")))
    )


def mean_steps_of_successes(success: Sequence[bool], steps: Sequence[int]) -> float:
    """Mean step count of successful episodes; nan when none succeeded."""
    s = _arr(success, "success") > 0.5
    n = _arr(steps, "steps")
    return float(np.mean(n[s])) if s.any() else float("nan")


@dataclass(frozen=True)
class Summary:
    n: int
    sr: float
    spl: float
    sspl: float
    mean_steps: float


def summarize(
    success: Sequence[bool],
    shortest: Sequence[float],
    travelled: Sequence[float],
    final_dist: Sequence[float],
    initial_dist: Sequence[float],
    steps: Sequence[int],
) -> Summary:
    return Summary(
        n=len(success),
        sr=success_rate(success),
        spl=spl(success, shortest, travelled),
        sspl=soft_spl(final_dist, initial_dist, shortest, travelled),
        mean_steps=mean_steps_of_successes(success, steps),
    )
