"""Short memory of obstacles, registered in the world with the frame pose, so that what
slid under the camera's lowest ray (the blind zone in front of the bumper) or out of the
field of view while turning still blocks the robot for `horizon_s` seconds."""

from __future__ import annotations

from collections import deque

import numpy as np

from shared.geometry import points_robot_to_world, points_world_to_robot


class ObstacleMemory:
    """Obstacle cell centres of recent frames in world coordinates."""

    def __init__(self, horizon_s: float = 2.0, max_frames: int = 64) -> None:
        self.horizon_s = horizon_s
        self._frames: deque[tuple[float, np.ndarray]] = deque(maxlen=max_frames)

    def __len__(self) -> int:
        return sum(len(p) for _, p in self._frames)

    def clear(self) -> None:
        self._frames.clear()

    def recall(self, pose: tuple[float, float, float], stamp: float) -> np.ndarray:
        """Remembered obstacles younger than the horizon, in the robot frame at `pose`."""
        while self._frames and stamp - self._frames[0][0] > self.horizon_s:
            self._frames.popleft()
        kept = [p for t, p in self._frames if t <= stamp]
        if not kept:
            return np.zeros((0, 2))
        return points_world_to_robot(np.concatenate(kept), pose)

    def add(self, obstacle_xy: np.ndarray, pose: tuple[float, float, float], stamp: float) -> None:
        """Store this frame's obstacles (robot frame at `pose`)."""
        if self._frames and stamp < self._frames[-1][0]:
            self._frames.clear()  # time went backwards (sim reset): old geometry is void
        if self.horizon_s > 0 and len(obstacle_xy):
            self._frames.append((stamp, points_robot_to_world(obstacle_xy, pose)))
