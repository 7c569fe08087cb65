"""Where an episode's steps and metres go: standing still, turning on the spot, forward
commands the arc check cut to nothing, the spin escape (and how often it starts where it
started before), and the metres commanded under each of the safety layer's reasons. Pure
numpy over a recorded trajectory; `bench/motion_profile.py` runs episodes through it."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

STILL_V = 0.05  # m/s: a command slower than this stands still (turning on the spot, or not)
REPEAT_M = 0.75  # an escape starting this near an earlier one's start is a repeat
SHARES = ("still", "turning", "cut")  # counted in steps, summarized as shares of all steps


@dataclass(frozen=True)
class MotionProfile:
    steps: int
    still: int  # steps commanding v < STILL_V
    turning: int  # of those, the steps turning on the spot (|w| > STILL_V)
    cut: int  # steps whose forward command the arc check cut to 0 ("+slowed", v = 0)
    spun_rad: float  # radians turned on the spot (|w| dt over the still steps)
    reversals: int  # changes of turn direction on the spot
    escapes: int  # spin escapes started
    repeats: int  # of those, started within REPEAT_M of an earlier one's start
    metres: dict[str, float]  # metres commanded (v dt) per reason, "+slowed" folded


def profile(
    v: Sequence[float],
    w: Sequence[float],
    reasons: Sequence[str],
    xy: np.ndarray,
    dt: float,
) -> MotionProfile:
    """`v`, `w` the commands step by step, `reasons` their reasons, `xy` (N, 2) the robot's
    positions when each was decided, `dt` the seconds a command lasts."""
    v = np.asarray(v, np.float64)
    w = np.asarray(w, np.float64)
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    n = len(v)
    if not (len(w) == len(reasons) == len(xy) == n):
        raise ValueError(
            f"{n} speeds, {len(w)} turn rates, {len(reasons)} reasons, {len(xy)} poses"
        )
    if not dt > 0:
        raise ValueError(f"dt={dt}: must be > 0 seconds")
    still = v < STILL_V
    turning = still & (np.abs(w) > STILL_V)
    signs = np.sign(w[turning])
    base = [r.split("+", 1)[0] for r in reasons]
    cut = sum(1 for r, s in zip(reasons, v, strict=True) if r.endswith("+slowed") and s == 0.0)
    starts = [k for k in range(n) if base[k] == "escape" and (k == 0 or base[k - 1] != "escape")]
    repeats = sum(
        1
        for i, k in enumerate(starts)
        if any(np.hypot(*(xy[k] - xy[j])) <= REPEAT_M for j in starts[:i])
    )
    metres: Counter[str] = Counter()
    for r, s in zip(base, v, strict=True):
        metres[r] += float(s) * dt
    return MotionProfile(
        steps=n,
        still=int(still.sum()),
        turning=int(turning.sum()),
        cut=cut,
        spun_rad=float(np.abs(w[still]).sum() * dt),
        reversals=int(np.count_nonzero(signs[1:] != signs[:-1])),
        escapes=len(starts),
        repeats=repeats,
        metres=dict(metres),
    )


def summarize(profiles: Sequence[MotionProfile]) -> dict[str, float | dict[str, float]]:
    """Means per episode (`still`, `turning` and `cut` as shares of all steps), the metres
    per reason as means per episode too."""
    if not profiles:
        raise ValueError("no episodes to summarize")
    n = len(profiles)
    total = sum(p.steps for p in profiles)
    out: dict[str, float | dict[str, float]] = {"episodes": float(n)}
    for f in fields(MotionProfile):
        if f.name == "metres":
            continue
        s = sum(getattr(p, f.name) for p in profiles)
        out[f.name] = s / total if f.name in SHARES else s / n
    metres: Counter[str] = Counter()
    for p in profiles:
        metres.update(p.metres)
    out["metres"] = {k: m / n for k, m in metres.most_common()}
    return out
