"""What the simulated base's encoders measure of its motion (`base/odom`, IR_SIM_ODOMETRY).

Each step the base moves by (forward, left, turn) in its own frame: what its commands (strayed
by the base error) and its drive's response to them made of it. Its encoders measure

    (forward, left) * (1 + scale_v + n_v),   turn * (1 + scale_w + n_w)

with scale_v, scale_w ~ N(0, sigma) once per episode (a wheel radius and a track known to a
few per cent) and n_v, n_w ~ N(0, sigma) every step, and the odometry pose adds that up from
the origin at the episode's start. The drive does not reach a commanded speed at once, so
even on an exact base the motion differs from the commands integrated. Drawn from the episode
id, so a benchmark row is the same on every run; sigma = 0 measures the motion exactly.
"""

from __future__ import annotations

from services.sim.base_error import episode_draws
from shared.messages import Pose
from shared.odometry import compose


class WheelOdometry:
    def __init__(self, sigma: float, episode_id: str = "") -> None:
        self._rng, (self.scale_v, self.scale_w) = episode_draws(
            "wheel odometry", sigma, episode_id, 2
        )
        self.sigma = float(sigma)
        self.pose = (0.0, 0.0, 0.0)
        self.v = self.w = 0.0  # the speeds measured over the last step

    def advance(self, moved: Pose, dt: float) -> None:
        """The base moved by `moved` (forward, left, turn in its frame at the step's start)
        in dt seconds: add what the encoders measured of it."""
        n_v, n_w = self._rng.normal(0.0, self.sigma, 2) if self.sigma > 0 else (0.0, 0.0)
        k_v, k_w = 1.0 + self.scale_v + float(n_v), 1.0 + self.scale_w + float(n_w)
        d = (moved[0] * k_v, moved[1] * k_v, moved[2] * k_w)
        self.pose = compose(self.pose, d)
        self.v, self.w = d[0] / dt, d[2] / dt
