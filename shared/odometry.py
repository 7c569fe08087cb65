"""The robot's motion between camera frames, for what carries a pose without the truth (the
estimated perception's position and yaw, the safety layer's obstacle memory).

A base that measures its own motion publishes it on `base/odom` (an `Odometry` message: its
pose in its own odometry frame, as a wheeled base's driver integrates its encoders). Where
that pose is there, fresh, at a frame and at the one before it, the motion between them is
the difference of the two; anywhere else the caller integrates the last command over the
interval, as before any base spoke. Only differences are used, so the odometry frame's origin
never matters, and a lost odometry message loses nothing: the next one still holds all of
the motion since the last frame."""

from __future__ import annotations

import math
from collections import Counter, deque

import numpy as np

from shared.geometry import wrap_angle
from shared.messages import Odometry, Pose

MAX_AGE_S = 0.25  # an odometry pose this far from a frame's stamp is not that frame's


def arc(pose: Pose, v: float, w: float, dt: float) -> Pose:
    """`pose` moved by the unicycle's exact arc at (v, w) for dt seconds."""
    x, y, th = pose
    if abs(w) < 1e-9:
        x, y = x + v * dt * np.cos(th), y + v * dt * np.sin(th)
    else:
        th2 = th + w * dt
        x += v / w * (np.sin(th2) - np.sin(th))
        y -= v / w * (np.cos(th2) - np.cos(th))
        th = th2
    return float(x), float(y), float(th)


def relative(a: Pose, b: Pose) -> Pose:
    """`b` in the frame of `a`: (forward, left, turn) from a to b."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    c, s = math.cos(a[2]), math.sin(a[2])
    return c * dx + s * dy, -s * dx + c * dy, wrap_angle(b[2] - a[2])


def compose(a: Pose, d: Pose) -> Pose:
    """`a` moved by `d`, a motion in a's own frame (the inverse of `relative`)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return a[0] + c * d[0] - s * d[1], a[1] + s * d[0] + c * d[1], a[2] + d[2]


def turned_moved(d: Pose) -> tuple[float, float]:
    """A motion as (radians turned, metres driven along the mean heading): the chord of an
    arc lies along the heading halfway through it, so moving `moved` along the start heading
    plus half of `turned` lands exactly where the arc does. Backwards is negative."""
    dist = math.hypot(d[0], d[1])
    if dist == 0.0:
        return d[2], 0.0
    along = math.cos(math.atan2(d[1], d[0]) - d[2] / 2.0)
    return d[2], dist if along >= 0.0 else -dist


class FrameMotion:
    """The base's measured motion from one camera frame to the next. `odometry` takes each
    `base/odom` message (the last `keep` are kept: a base may publish faster than frames come,
    and a frame's own pose may arrive just after it, so the one nearest the frame's stamp is
    taken); `between(stamp, episode)` at each frame returns the motion since the
    previous frame (in that frame's robot frame) when both have an odometry pose, else None,
    and counts the frames it measured ("odometry") and those it left to the commands
    ("commands")."""

    def __init__(self, use: bool = True, max_age_s: float = MAX_AGE_S, keep: int = 64) -> None:
        self.use = use
        self.max_age_s = max_age_s
        self.recent: deque[Odometry] = deque(maxlen=keep)
        # the previous frame: (episode, stamp, the odometry pose it took or None)
        self._previous: tuple[str, float, Pose | None] | None = None
        self.counts: Counter[str] = Counter()

    def odometry(self, msg: Odometry) -> None:
        self.recent.append(msg)

    def _pose_at(self, stamp: float, episode: str) -> Pose | None:
        # not the base's poses of another episode (the simulator reset them to the origin)
        ours = [
            m for m in self.recent if not (m.episode_id and episode and m.episode_id != episode)
        ]
        if not self.use or not ours:
            return None
        o = min(ours, key=lambda m: abs(m.stamp - stamp))
        return o.pose if abs(o.stamp - stamp) <= self.max_age_s else None

    def between(self, stamp: float, episode: str = "") -> Pose | None:
        pose = self._pose_at(stamp, episode)
        prev, self._previous = self._previous, (episode, stamp, pose)
        if prev is None or prev[0] != episode or stamp < prev[1]:
            return None  # the first frame of a run: nothing to difference yet
        # the previous frame's pose as used then; where it had none (its odometry came after
        # it: the first frame of an episode, or messages overtaking one another on the way),
        # the one nearest its stamp now, for the commands carried it up to there
        start = prev[2] if prev[2] is not None else self._pose_at(prev[1], episode)
        if pose is None or start is None:
            self.counts["commands"] += 1
            return None
        self.counts["odometry"] += 1
        return relative(start, pose)
