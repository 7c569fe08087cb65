"""`intent say`: directional instructions -> a timed or turn-triggered sequence of intents.

Grammar (case-insensitive; words not listed are errors, so typos do not pass silently)::

    instruction := step (SEP step)*
    SEP         := "," | ";" | "then" | "and" | "and then"      (any mix: ", then")
    step        := action [duration] [place]
    action      := STRAIGHT                         heading 0
                 | ("turn" | "go") DIR [ANGLE]      +90 left / -90 right, or the ANGLE given
                 | ("bear" | "slight" | "slightly" | "veer") DIR      +-45
                 | "turn around" | "go back" | "u-turn"                180
    STRAIGHT    := "go straight" | "straight" | "go forward" | "forward" | "continue"
                 | "keep going" | "straight on" | "straight ahead"
    DIR         := "left" | "right"
    ANGLE       := NUMBER ["deg" | "degrees" | "degree"]
    duration    := "for" NUMBER ("s" | "sec" | "secs" | "second" | "seconds"
                                | "m" | "meter" | "meters" | "metre" | "metres")
    place       := "at the" ("end" | "junction" | "corner" | "door" | "next turn" | "next junction")

Semantics. Each step targets a world heading = the robot's heading when the step starts + the
step's angle, so the intent (sent in the robot frame) shrinks to 0 as the robot turns.
A straight step ends after its duration (default `straight_s` seconds; metres are measured
from the pose). A turn without a duration is *turn-triggered*: it ends once the heading is
within `turn_tol` of its target. `place` words only say the turn comes after the previous
step; the GT stack has no junction detector, so the previous step's duration decides when.
After the last step its heading is held for `hold_s`, then the sequence is done.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from shared.geometry import wrap_angle


class SayError(ValueError):
    """An instruction the grammar does not accept; names the offending words."""


@dataclass(frozen=True)
class Step:
    angle: float  # radians, relative to the heading at step start (+ = left)
    seconds: float | None = None  # timed end
    metres: float | None = None  # distance-triggered end
    turn: bool = False  # turn-triggered end when no duration is given

    def describe(self) -> str:
        end = (
            f"for {self.seconds:g} s"
            if self.seconds is not None
            else f"for {self.metres:g} m"
            if self.metres is not None
            else "until turned"
            if self.turn
            else "default time"
        )
        return f"heading {math.degrees(self.angle):+.0f} deg {end}"


_STRAIGHT = r"(?:go straight|straight (?:on|ahead)|straight|go forward|forward|continue|keep going)"
_STEP = re.compile(
    rf"^(?:(?P<straight>{_STRAIGHT})"
    r"|(?P<around>turn around|go back|u-turn)"
    r"|(?:(?P<soft>bear|slight|slightly|veer)\s+(?P<sdir>left|right))"
    r"|(?:(?:turn|go)\s+(?P<dir>left|right)(?:\s+(?P<deg>\d+(?:\.\d+)?)\s*(?:deg|degrees|degree)?)?))"
    r"(?:\s+for\s+(?P<num>\d+(?:\.\d+)?)\s*(?P<unit>s|secs?|seconds?|m|meters?|metres?))?"
    r"(?:\s+at the (?:end|junction|corner|door|next turn|next junction))?$"
)
_SEP = re.compile(r"\s*(?:,|;|\band then\b|\bthen\b|\band\b)\s*")


def parse(text: str) -> list[Step]:
    """Steps of one instruction; SayError naming the part that does not parse."""
    parts = [p.strip() for p in _SEP.split(text.lower().strip().rstrip(".!")) if p.strip()]
    if not parts:
        raise SayError(f"empty instruction {text!r}; try 'go straight, then turn right'")
    steps: list[Step] = []
    for part in parts:
        m = _STEP.match(re.sub(r"\s+", " ", part))
        if m is None:
            raise SayError(
                f"cannot parse {part!r} in {text!r}; expected e.g. 'go straight for 3 s', "
                "'turn left', 'bear right', 'turn around', 'turn right 30 deg'"
            )
        if m["straight"]:
            angle, turn = 0.0, False
        elif m["around"]:
            angle, turn = math.pi, True
        elif m["soft"]:
            angle, turn = math.radians(45.0 if m["sdir"] == "left" else -45.0), True
        else:
            deg = float(m["deg"]) if m["deg"] else 90.0
            angle, turn = math.radians(deg if m["dir"] == "left" else -deg), True
        seconds = metres = None
        if m["num"]:
            value = float(m["num"])
            if m["unit"].startswith("m"):
                metres = value
            else:
                seconds = value
        steps.append(Step(angle, seconds, metres, turn))
    return steps


class SayRunner:
    """Plays steps against time and pose. `update` returns the intent angle in the robot
    frame, or None when the sequence is done."""

    def __init__(
        self,
        steps: list[Step],
        straight_s: float = 3.0,
        hold_s: float = 2.0,
        turn_tol_deg: float = 10.0,
    ) -> None:
        self.steps = steps
        self.straight_s = straight_s
        self.hold_s = hold_s
        self.turn_tol = math.radians(turn_tol_deg)
        self.index = 0
        self._start: tuple[float, tuple[float, float, float]] | None = None
        self._target = 0.0
        self._hold_until: float | None = None

    @property
    def done(self) -> bool:
        return self.index >= len(self.steps)

    def _finished(self, step: Step, now: float, pose: tuple[float, float, float]) -> bool:
        assert self._start is not None
        t0, p0 = self._start
        if step.seconds is not None:
            return now - t0 >= step.seconds
        if step.metres is not None:
            return math.hypot(pose[0] - p0[0], pose[1] - p0[1]) >= step.metres
        if step.turn:
            return abs(wrap_angle(self._target - pose[2])) <= self.turn_tol
        return now - t0 >= self.straight_s

    def update(self, now: float, pose: tuple[float, float, float]) -> float | None:
        while not self.done:
            step = self.steps[self.index]
            if self._start is None:
                self._start = (now, pose)
                self._target = wrap_angle(pose[2] + step.angle)
            if self._hold_until is not None:
                if now < self._hold_until:
                    return wrap_angle(self._target - pose[2])
                self.index += 1
                break
            if not self._finished(step, now, pose):
                return wrap_angle(self._target - pose[2])
            if self.index == len(self.steps) - 1:
                self._hold_until = now + self.hold_s
                continue
            self.index += 1
            self._start = None
        return None
