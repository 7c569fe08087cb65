"""Short memory of obstacles, registered in the world with the frame pose (or, when frames
carry no pose, with odometry integrated from the commands sent), so that what slid under the
camera's lowest ray (the blind zone in front of the bumper) or out of the field of view while
turning still blocks the robot for `horizon_s` seconds."""

from __future__ import annotations

from collections import deque

import numpy as np

from shared.geometry import points_robot_to_world, points_world_to_robot
from shared.odometry import arc, compose


class _WorldFrames:
    """Point sets of recent frames in world coordinates, several per frame (`slots`),
    forgotten after `horizon_s`; a stamp earlier than the newest one (a sim reset) voids them."""

    def __init__(
        self, horizon_s: float, slots: int, max_frames: int | None = None, min_gap_s: float = 0.0
    ) -> None:
        self.horizon_s, self.slots, self.min_gap_s = horizon_s, slots, min_gap_s
        self._frames: deque[tuple[float, tuple[np.ndarray, ...]]] = deque(maxlen=max_frames)

    def __len__(self) -> int:
        return sum(len(p) for _, ps in self._frames for p in ps)

    def clear(self) -> None:
        self._frames.clear()

    def _reset_if_back(self, stamp: float) -> None:
        if self._frames and stamp < self._frames[-1][0]:
            self._frames.clear()  # time went backwards (sim reset): old geometry is void

    def _forget(self, stamp: float) -> None:
        while self._frames and stamp - self._frames[0][0] > self.horizon_s:
            self._frames.popleft()

    def _push(self, stamp: float, pose: tuple[float, float, float], *xy: np.ndarray) -> None:
        """Store one frame's robot-frame point sets; too soon after the last kept: skipped.
        Frames past the horizon go here too, not only when recalled: a memory recalled only
        now and then (the floor, for an escape) must not grow with every frame between."""
        self._reset_if_back(stamp)
        self._forget(stamp)
        if self.horizon_s <= 0 or (self._frames and stamp - self._frames[-1][0] < self.min_gap_s):
            return
        self._frames.append((stamp, tuple(points_robot_to_world(p, pose) for p in xy)))

    def _recall(self, pose: tuple[float, float, float], stamp: float) -> list[np.ndarray]:
        """Each slot's points younger than the horizon, in the robot frame at `pose`."""
        self._forget(stamp)
        kept = [ps for t, ps in self._frames if t <= stamp]
        if not kept:
            return [np.zeros((0, 2)) for _ in range(self.slots)]
        return [
            points_world_to_robot(np.concatenate([ps[k] for ps in kept]), pose)
            for k in range(self.slots)
        ]


class ObstacleMemory(_WorldFrames):
    """Obstacle cell centres of recent frames in world coordinates."""

    def __init__(self, horizon_s: float = 2.0, max_frames: int = 64) -> None:
        super().__init__(horizon_s, slots=1, max_frames=max_frames)

    def recall(self, pose: tuple[float, float, float], stamp: float) -> np.ndarray:
        """Remembered obstacles younger than the horizon, in the robot frame at `pose`."""
        return self._recall(pose, stamp)[0]

    def add(self, obstacle_xy: np.ndarray, pose: tuple[float, float, float], stamp: float) -> None:
        """Store this frame's obstacles (robot frame at `pose`); a frame without any adds none."""
        self._reset_if_back(stamp)
        if len(obstacle_xy):
            self._push(stamp, pose, obstacle_xy)


class FloorMemory(_WorldFrames):
    """The floor seen free and the obstacles seen over the last `horizon_s` seconds, in world
    coordinates (cell centres, every `stride`-th row and column of the grid), for planning a
    way round what blocks the robot: the door it drove past and the side of the table it saw
    before it turned to face the wall. Frames closer than `min_gap_s` to the last one kept are
    skipped, so a fast camera does not multiply the points."""

    def __init__(self, horizon_s: float = 20.0, stride: int = 2, min_gap_s: float = 0.2) -> None:
        super().__init__(horizon_s, slots=2, min_gap_s=min_gap_s)
        self.stride = stride

    def add(
        self,
        free_xy: np.ndarray,
        obstacle_xy: np.ndarray,
        pose: tuple[float, float, float],
        stamp: float,
    ) -> None:
        """Store one frame's free cells and obstacle cells (robot frame at `pose`)."""
        self._push(stamp, pose, free_xy, obstacle_xy)

    def recall(
        self, pose: tuple[float, float, float], stamp: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """(free, obstacle) points younger than the horizon, in the robot frame at `pose`."""
        free, obstacles = self._recall(pose, stamp)
        return free, obstacles


class Odometry:
    """The robot's pose in an odometry frame, from frame stamp to frame stamp: the (v, w)
    commanded between them (the unicycle's exact arc), or the motion the base measured
    (`follow`). A stamp earlier than the last one (a reset) starts a new frame at the origin.
    Only its drift over the memory's horizon matters."""

    def __init__(self) -> None:
        self.pose = (0.0, 0.0, 0.0)
        self._stamp: float | None = None

    def _restart(self, stamp: float) -> bool:
        if self._stamp is None or stamp < self._stamp:
            self.pose, self._stamp = (0.0, 0.0, 0.0), stamp
            return True
        return False

    def advance(self, stamp: float, v: float, w: float) -> tuple[float, float, float]:
        if not self._restart(stamp):
            self.pose, self._stamp = arc(self.pose, v, w, stamp - self._stamp), stamp
        return self.pose

    def follow(
        self, stamp: float, motion: tuple[float, float, float]
    ) -> tuple[float, float, float]:
        """The pose moved by `motion` (forward, left, turn in the robot frame): the base's own
        measure since the last stamp."""
        if not self._restart(stamp):
            self.pose, self._stamp = compose(self.pose, motion), stamp
        return self.pose
