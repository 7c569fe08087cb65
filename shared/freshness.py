"""Message age judged on the receiver's clock alone, so a sender whose clock is off by any
constant amount is neither always stale nor always fresh.

For each key the receiver keeps the smallest `receive time - stamp` seen over the last
`window_s` seconds of arrivals. That minimum is the two clocks' offset plus the quickest
delivery seen; a message's age is how much later than that quickest delivery it arrived.
A message delivered late (a backlog after a stalled link, a replayed old one) has a large age;
a constant clock offset cancels out. A sender whose clock steps back by D seconds looks D
seconds stale until the old minimum leaves the window (at most `window_s`); a step forward is
absorbed at once. The first message on a key has age 0."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

WINDOW_S = 10.0


@dataclass
class Freshness:
    window_s: float = WINDOW_S
    # per key: (receive time, receive - stamp), receive times increasing, delays increasing:
    # a monotonic queue, so its head is the window's minimum
    _best: dict[str, deque[tuple[float, float]]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.window_s > 0:
            raise ValueError(f"freshness window {self.window_s!r} s: must be > 0")

    def age(self, key: str, stamp: float, received: float) -> float:
        """Seconds this message arrived later than the quickest delivery on `key` lately."""
        delay = received - stamp
        q = self._best.setdefault(key, deque())
        while q and q[0][0] < received - self.window_s:
            q.popleft()
        while q and q[-1][1] >= delay:
            q.pop()
        q.append((received, delay))
        return delay - q[0][1]
