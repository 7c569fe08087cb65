"""Where a failed episode stood: the spot it spent most of its steps at, and what lies there (a
door, the goal, neither), with the safety layer's reasons counted. Pure numpy over a recorded
trajectory; `bench/failure_census.py` runs the failed episodes of a results file through it."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

DWELL_M = 0.4  # the neighbourhood a step's dwell counts the other steps in
DOOR_M = 1.0  # a dwell spot this near a door's centre is "door"
GOAL_M = 1.5  # ... this near the goal object's centre (checked first) is "goal"
PLACES = ("goal", "door", "other")


@dataclass(frozen=True)
class Census:
    spot: tuple[float, float]  # the step with the most other steps within DWELL_M
    dwell: int  # how many steps (itself included) lie within DWELL_M of it
    place: str  # one of PLACES
    door_m: float  # the spot's distance to the nearest door centre (inf without doors)
    goal_m: float  # ... to the goal object's centre
    reasons: dict[str, int]  # the safety layer's reasons, "+slowed" folded into their base


def census(
    xy: np.ndarray,
    reasons: Sequence[str],
    doors: np.ndarray,
    goal: tuple[float, float],
) -> Census:
    """`xy` (N, 2) the robot's positions step by step, `reasons` their commands' reasons,
    `doors` (D, 2) door centres, `goal` the goal object's centre."""
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    if len(xy) == 0:
        raise ValueError("an empty trajectory has no spot")
    if len(reasons) != len(xy):
        raise ValueError(f"{len(reasons)} reasons for {len(xy)} steps")
    near = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1)) <= DWELL_M
    dwell = near.sum(axis=1)
    k = int(np.argmax(dwell))  # ties: the first such step
    spot = xy[k]
    doors = np.asarray(doors, np.float64).reshape(-1, 2)
    door_m = float(np.hypot(*(doors - spot).T).min()) if len(doors) else float("inf")
    goal_m = float(np.hypot(spot[0] - goal[0], spot[1] - goal[1]))
    place = "goal" if goal_m <= GOAL_M else "door" if door_m <= DOOR_M else "other"
    folded = Counter(r.split("+", 1)[0] for r in reasons)
    return Census(
        (float(spot[0]), float(spot[1])), int(dwell[k]), place, door_m, goal_m, dict(folded)
    )
