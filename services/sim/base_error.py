"""How far the simulated base strays from its commands, as a wheeled base's odometry does.

A real base does not drive exactly the (v, w) it is sent: its wheels' radii and track are
known to a few per cent, and they slip. Whatever integrates the commands (the estimated
perception's position and yaw, the safety layer's obstacle memory) then drifts from the
truth. With a relative error `sigma` the base drives, each step,

    v' = v * (1 + scale_v + n_v),   w' = w * (1 + scale_w + n_w) + curvature * |v'|

with scale_v, scale_w ~ N(0, sigma) and curvature ~ N(0, sigma) rad/m drawn once per
episode (unequal wheel radii and an uncertain track, the systematic errors of odometry) and
n_v, n_w ~ N(0, sigma) every step (slip). Drawn from the episode id, so a benchmark row is
the same on every run. sigma = 0 (the default) drives the commands exactly.
"""

from __future__ import annotations

import zlib

import numpy as np

MAX_SIGMA = 0.5  # the largest relative error the simulator accepts


def episode_draws(
    name: str, sigma: float, episode_id: str, n: int
) -> tuple[np.random.Generator, list[float]]:
    """For a relative error `name` of one episode: its generator (seeded by the name and the
    episode id, so the same on every run) and its n per-episode draws N(0, sigma), zeros at
    sigma 0. Refuses a sigma outside [0, MAX_SIGMA], naming it."""
    if not 0.0 <= sigma <= MAX_SIGMA:
        raise ValueError(f"{name} sigma={sigma!r} must be in [0, {MAX_SIGMA}] (relative)")
    rng = np.random.default_rng(zlib.crc32(f"{name.replace(' ', '-')}/{episode_id}".encode()))
    draws = [float(x) for x in rng.normal(0.0, sigma, n)] if sigma > 0 else [0.0] * n
    return rng, draws


class BaseError:
    """One episode's draw of the base's error; `apply` is the motion the base makes."""

    def __init__(self, sigma: float, episode_id: str = "") -> None:
        self._rng, (self.scale_v, self.scale_w, self.curvature) = episode_draws(
            "base error", sigma, episode_id, 3
        )
        self.sigma = float(sigma)

    def apply(self, v: float, w: float) -> tuple[float, float]:
        """The (v, w) the base drives when commanded (v, w); factors are kept within [0, 2]
        so an error never reverses a command."""
        if self.sigma == 0.0:
            return float(v), float(w)
        n_v, n_w = self._rng.normal(0.0, self.sigma, 2)
        v_out = float(v) * float(np.clip(1.0 + self.scale_v + n_v, 0.0, 2.0))
        w_out = float(w) * float(np.clip(1.0 + self.scale_w + n_w, 0.0, 2.0))
        return v_out, w_out + self.curvature * abs(v_out)
