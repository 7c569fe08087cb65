"""Intent selection: the latest intent of every source, the operator-selected source, and the
fallback to the planner's intent when the selected source has nothing fresh. Pure, no Zenoh."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

PLANNER = "planner"
NONE = "none"
NO_INTENT = (0.0, 0.0)  # what the network was trained with when no intent is known


@dataclass
class HeldIntent:
    vector: tuple[float, float]  # (cos, sin) robot frame, or world frame if `world`
    world: bool
    stamp: float  # the sender's clock: orders one sender's intents, never compared with ours
    ttl_s: float
    received: float  # our clock when it arrived: the lifetime counts from here

    def fresh(self, now: float) -> bool:
        return now - self.received <= self.ttl_s


@dataclass
class Resolved:
    vector: tuple[float, float]  # (cos, sin) in the robot frame
    source: str  # the source whose intent is used ("none" when none is)
    fallback: bool  # True when the selected source had no fresh intent


@dataclass
class IntentSelector:
    selected: str = PLANNER
    hold_planner: bool = True  # no valid intent in this frame: the planner's held one, if fresh
    held: dict[str, HeldIntent] = field(default_factory=dict)
    fallbacks: int = 0
    used: dict[str, int] = field(default_factory=dict)

    def select(self, source: str) -> None:
        self.selected = source

    def offer(
        self,
        source: str,
        angle: float,
        world: bool,
        stamp: float,
        ttl_s: float,
        received: float,
        vector: tuple[float, float] | None = None,
    ) -> None:
        """Hold the newest intent of `source`; an older stamp than the held one is ignored.
        It stays fresh for `ttl_s` after `received` (this host's clock), so a sender whose
        clock is off neither expires its intents at once nor keeps them alive forever."""
        prev = self.held.get(source)
        if prev is not None and stamp < prev.stamp:
            return
        v = vector if (vector is not None and not world) else (math.cos(angle), math.sin(angle))
        self.held[source] = HeldIntent((float(v[0]), float(v[1])), world, stamp, ttl_s, received)

    def _robot_vector(self, h: HeldIntent, yaw: float) -> tuple[float, float]:
        if not h.world:
            return h.vector
        a = math.atan2(h.vector[1], h.vector[0]) - yaw  # world heading -> robot frame
        return (math.cos(a), math.sin(a))

    def resolve(
        self, now: float, yaw: float, planner_vector: tuple[float, float] | None
    ) -> Resolved:
        """Intent for this frame. `planner_vector` is the guidance's own intent (None = invalid)."""
        if self.selected == NONE:
            r = Resolved(NO_INTENT, NONE, False)
        elif self.selected == PLANNER:
            r = self._planner(now, yaw, planner_vector, fallback=False)
        else:
            h = self.held.get(self.selected)
            if h is not None and h.fresh(now):
                r = Resolved(self._robot_vector(h, yaw), self.selected, False)
            else:
                self.fallbacks += 1
                r = self._planner(now, yaw, planner_vector, fallback=True)
        self.used[r.source] = self.used.get(r.source, 0) + 1
        return r

    def _planner(
        self, now: float, yaw: float, guidance_vector: tuple[float, float] | None, fallback: bool
    ) -> Resolved:
        if guidance_vector is not None:  # the guidance of this very frame: freshest there is
            return Resolved(guidance_vector, PLANNER, fallback)
        h = self.held.get(PLANNER) if self.hold_planner else None
        if h is not None and h.fresh(now):
            return Resolved(self._robot_vector(h, yaw), PLANNER, fallback)
        return Resolved(NO_INTENT, NONE, fallback)
