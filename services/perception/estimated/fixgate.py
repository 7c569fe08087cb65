"""A fix that jumps held until others confirm it.

VLAD-PR tracked carries the robot's position and heading by odometry from one fix to the
next: a PnP position from the localised map image, a yaw from the essential matrix. Between
fixes a base that does what it is told moves the truth no further from the carried value
than the odometry's drift, a few centimetres and degrees. A fix far from the carried value is
then either the end of a long drift or a wrong fix: a frame whose matches land on a look-alike
object (the furniture shares a bank of patterns), a yaw that flips. Wrong fixes come alone or
in pairs; right ones in runs, frame after frame. So a fix within `max_jump` of the carried
value is taken; one beyond it is held, and taken once `confirm` held fixes within `window`
frames agree with each other (as offsets from the carried value, within `agree`).
"""

from __future__ import annotations

import math

import numpy as np

from shared.geometry import wrap_angle

# the PnP position: validation scenes 900-911 (48 VLAD-PR episodes, every fix replayed
# against the truth): frames with the tracked position > 0.5 m off 10.5 % -> 4.6 %
POSITION_JUMP_M = 0.5
POSITION_AGREE_M = 0.3
# the essential-matrix yaw: after the first position fix, 10 of 14 jumps beyond 15 deg on
# those episodes left the yaw 12-175 deg off (a flip among them), 4 were their corrections
YAW_JUMP = math.radians(15.0)
YAW_AGREE = math.radians(10.0)
CONFIRM = 3
WINDOW = 10  # frames


class FixGate:
    """`accept(frame, carried, fix)`: whether to take `fix` over the `carried` value. Vectors
    (positions) by Euclidean distance; `angular` values (radians) by wrapped difference."""

    def __init__(
        self,
        max_jump: float,
        agree: float,
        confirm: int = CONFIRM,
        window: int = WINDOW,
        angular: bool = False,
    ) -> None:
        if max_jump <= 0 or agree <= 0:
            raise ValueError(f"max_jump={max_jump!r} and agree={agree!r} must be > 0")
        if confirm < 1 or window < 1:
            raise ValueError(f"confirm={confirm!r} and window={window!r} must be >= 1")
        self.max_jump = max_jump
        self.agree = agree
        self.confirm = confirm
        self.window = window
        self.angular = angular
        self._held: list[tuple[int, np.ndarray]] = []  # (frame, offset from the carried value)
        self.taken = 0
        self.held = 0  # fixes not taken (some later taken on confirmation)
        self.confirmed = 0  # jumps taken on confirmation

    def reset(self) -> None:
        self._held.clear()

    def _offset(self, carried, fix) -> np.ndarray:
        d = np.atleast_1d(np.asarray(fix, np.float64) - np.asarray(carried, np.float64))
        return wrap_angle(d) if self.angular else d

    def accept(self, frame: int, carried, fix) -> bool:
        offset = self._offset(carried, fix)
        if float(np.linalg.norm(offset)) <= self.max_jump:
            self._held.clear()
            self.taken += 1
            return True
        self._held = [(f, o) for f, o in self._held if frame - f < self.window]
        self._held.append((frame, offset))
        if len(self._held) >= self.confirm:
            last = [o for _, o in self._held[-self.confirm :]]
            spread = [self._offset(offset, o) for o in last]
            if all(float(np.linalg.norm(s)) <= self.agree for s in spread):
                self._held.clear()
                self.taken += 1
                self.confirmed += 1
                return True
        self.held += 1
        return False
