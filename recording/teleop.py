"""`intentreact teleop`: keyboard driving through the safety service. Keys change the
operator's (v, w); the tool republishes it on `teleop/cmd` at a steady rate, and safety
clamps it, checks the arc on the BEV and stops when it stops coming (teleop_timeout_s) — the
operator never bypasses the watchdog. Keys come from the terminal (raw mode) or, for tests
and scripted drives, from a script: "w w:3 a:1.5 x" = press w, press w and hold 3 s, ..."""

from __future__ import annotations

import select
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

V_STEP, W_STEP = 0.1, 0.25  # m/s and rad/s per key press
V_MAX, W_MAX = 0.5, 1.0  # the tool's own caps (safety applies its configured ones too)
HELP = "w/s faster/slower, a/d turn left/right, x or space stop, q quit"


class ScriptError(ValueError):
    pass


@dataclass
class TeleopState:
    v: float = 0.0
    w: float = 0.0
    quit: bool = False

    def key(self, ch: str) -> None:
        if ch == "w":
            self.v = min(V_MAX, round(self.v + V_STEP, 6))
        elif ch == "s":
            self.v = max(0.0, round(self.v - V_STEP, 6))
        elif ch == "a":
            self.w = min(W_MAX, round(self.w + W_STEP, 6))
        elif ch == "d":
            self.w = max(-W_MAX, round(self.w - W_STEP, 6))
        elif ch in ("x", " "):
            self.v = self.w = 0.0
        elif ch == "q":
            self.v = self.w = 0.0
            self.quit = True


def parse_script(text: str) -> list[tuple[str, float]]:
    """'w w:3 a:1.5 x q' -> [(key, seconds to hold after pressing it)]."""
    out = []
    for tok in text.split():
        k, _, t = tok.partition(":")
        if k == "space":
            k = " "
        if len(k) != 1 or k not in "wsadx q":
            raise ScriptError(f"script token {tok!r}: key must be one of w s a d x space q")
        try:
            hold = float(t) if t else 0.0
        except ValueError as e:
            raise ScriptError(f"script token {tok!r}: hold time must be seconds") from e
        if hold < 0:
            raise ScriptError(f"script token {tok!r}: negative hold time")
        out.append((k, hold))
    return out


def scripted_keys(script: list[tuple[str, float]]) -> Callable[[float], Iterator[str]]:
    """A key source replaying `script`: yields the keys due by each poll."""
    due = []
    t = 0.0
    for k, hold in script:
        due.append((t, k))
        t += hold
    if not due or due[-1][1] != "q":
        due.append((t, "q"))  # a script ends the drive (and stops the robot) when it ends
    start: list[float] = []

    def poll(_timeout: float) -> Iterator[str]:
        now = time.monotonic()
        if not start:
            start.append(now)
        while due and now - start[0] >= due[0][0]:
            yield due.pop(0)[1]
        time.sleep(_timeout)

    return poll


def terminal_keys() -> tuple[Callable[[float], Iterator[str]], Callable[[], None]]:
    """Raw-mode stdin key source and the function that restores the terminal."""
    import termios
    import tty

    fd = sys.stdin.fileno()
    old = termios.tcgetattr(fd)
    tty.setcbreak(fd)

    def poll(timeout: float) -> Iterator[str]:
        r, _, _ = select.select([sys.stdin], [], [], timeout)
        if r:
            yield sys.stdin.read(1)

    return poll, lambda: termios.tcsetattr(fd, termios.TCSADRAIN, old)


def drive(
    publish: Callable[[float, float], None],
    poll: Callable[[float], Iterator[str]],
    rate_hz: float = 10.0,
    echo: Callable[[str], None] = lambda _s: None,
    stop: Callable[[], bool] = lambda: False,
) -> TeleopState:
    """Until 'q' (or `stop()`): apply keys, publish the state every 1/rate_hz seconds."""
    state = TeleopState()
    while not state.quit and not stop():
        for ch in poll(1.0 / rate_hz):
            before = (state.v, state.w)
            state.key(ch)
            if (state.v, state.w) != before:
                echo(f"v={state.v:.2f} m/s  w={state.w:.2f} rad/s")
        publish(state.v, state.w)
    publish(0.0, 0.0)  # leave the robot stopped, not coasting until the timeout
    return state
