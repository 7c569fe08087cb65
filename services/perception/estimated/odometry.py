"""How the base really turns, learned from the yaw fixes: a calibration of the odometry.

Between yaw fixes the estimated perception carries its heading by the commanded turn rate.
A real base turns by more or less than it is told (an uncertain track, wheels of unequal
radius that curve a straight drive), and the carried heading drifts. Each pair of
successive accepted yaw fixes measures that drift over the stretch between them:

    yaw_fix2 - yaw_fix1 - sum(turned) = gain * sum(turned) + curvature * sum(|moved|)

`OdometryCalibration` fits (gain, curvature) to those stretches by least squares with a
ridge prior toward an exact base, and corrects every later step's turn by them. A stretch
whose residual lies further from the fit than the largest error the model allows (|gain|,
|curvature| <= LIMIT) plus GATE is left out: the fix that ends it is wrong.
"""

from __future__ import annotations

import math

import numpy as np

from shared.geometry import wrap_angle

PRIOR = 0.05  # the ridge: as much evidence for an exact base as ~20 frames of turning
GATE = math.radians(10.0)  # beyond what the model could explain: no evidence
LIMIT = 0.5  # |gain| and |curvature (rad/m)| are kept within this


class OdometryCalibration:
    """`turn(turned, moved)` corrects one step's commanded turn; `fix(yaw)` takes a measured
    heading and learns from the stretch since the previous one."""

    def __init__(self, prior: float = PRIOR, gate: float = GATE) -> None:
        if prior <= 0:
            raise ValueError(f"prior={prior!r} must be > 0")
        self._a = prior * np.eye(2)
        self._b = np.zeros(2)
        self._gate = gate
        self._since = np.zeros(2)  # commanded turn (rad) and |distance| (m) since the last fix
        self._last: float | None = None
        self.gain = 0.0
        self.curvature = 0.0
        self.stretches = 0  # stretches learned from
        self.rejected = 0  # stretches left out by the gate

    def turn(self, turned: float, moved: float) -> float:
        """The turn the base made, by the calibration, when commanded `turned` over `moved`."""
        self._since += (turned, abs(moved))
        return turned * (1.0 + self.gain) + self.curvature * abs(moved)

    def fix(self, yaw: float) -> None:
        if self._last is not None and self._since.any():
            x = self._since.copy()
            r = wrap_angle(yaw - self._last - x[0])
            if abs(r - x @ (self.gain, self.curvature)) > self._gate + LIMIT * x.sum():
                self.rejected += 1
            else:
                self._a += np.outer(x, x)
                self._b += x * r
                gain, curvature = np.linalg.solve(self._a, self._b)
                self.gain = float(np.clip(gain, -LIMIT, LIMIT))
                self.curvature = float(np.clip(curvature, -LIMIT, LIMIT))
                self.stretches += 1
        self._last = yaw
        self._since[:] = 0.0
