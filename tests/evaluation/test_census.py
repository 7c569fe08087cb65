"""Where a failed episode stood: the dwell spot and its place, on made-up trajectories."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from evaluation.census import census
from evaluation.experiments import Job

REPO = Path(__file__).resolve().parents[2]


def _spin_at(x: float, y: float, n: int) -> list[tuple[float, float]]:
    return [(x + 0.01 * np.cos(k), y + 0.01 * np.sin(k)) for k in range(n)]


def test_the_spot_is_where_the_most_steps_were_and_its_place_is_named():
    drive = [(0.1 * k, 0.0) for k in range(21)]  # 2 m along x, 0.1 m a step (9 in 0.4 m)
    xy = drive + _spin_at(3.0, 0.0, 50) + [(3.3, 0.0)]  # ... a spin 1 m on, one step beyond
    reasons = ["free"] * 21 + ["rotate", "turn_in_place+slowed"] * 25 + ["free"]
    door = census(xy, reasons, doors=[(3.5, 0.5), (-4.0, 0.0)], goal=(8.0, 0.0))
    assert door.place == "door" and door.dwell == 50 + 1  # the spin and the step 0.3 m on
    assert door.spot == pytest.approx((3.0, 0.0), abs=0.02)
    assert door.door_m == pytest.approx(np.hypot(0.5, 0.5), abs=0.02)
    assert door.reasons == {"free": 22, "rotate": 25, "turn_in_place": 25}
    # the goal is checked first: a spot near both is the goal's
    assert census(xy, reasons, doors=[(3.5, 0.5)], goal=(3.0, 1.2)).place == "goal"
    far = census(xy, reasons, doors=[(0.0, 3.0)], goal=(8.0, 0.0))
    assert far.place == "other" and far.goal_m == pytest.approx(5.0, abs=0.02)
    assert census(xy, reasons, doors=np.zeros((0, 2)), goal=(8.0, 0.0)).door_m == float("inf")


def test_bad_trajectories_are_refused_naming_the_problem():
    with pytest.raises(ValueError, match="empty trajectory"):
        census(np.zeros((0, 2)), [], [(0.0, 0.0)], (1.0, 1.0))
    with pytest.raises(ValueError, match="2 reasons for 3 steps"):
        census([(0.0, 0.0)] * 3, ["free"] * 2, [(0.0, 0.0)], (1.0, 1.0))


def test_the_census_script_reruns_exactly_the_failed_episodes_of_a_method():
    sys.path.insert(0, str(REPO / "bench"))
    from failure_census import failed_jobs

    jobs = [
        Job("main", "intentreact", 900, "imitate", 1),
        Job("opposite", "intentreact", 900, "imitate", 0, heading_offset_deg=180.0),
        Job("main", "tango", 900, "imitate", 1),
    ]
    rows = [{"key": j.key, "method": j.method, "experiment": j.experiment} for j in jobs]
    for r, ok in zip(rows, (False, False, False), strict=True):
        r["success"] = ok
    rows.append({"key": "main|intentreact|901|reverse|0|0|0", "method": "intentreact"})
    rows[-1] |= {"experiment": "main", "success": True}
    rows.append({"key": "main|intentreact|902|reverse|0|0|0", "method": "intentreact"})
    rows[-1] |= {"experiment": "main", "error": "no episode"}
    assert failed_jobs(rows, "intentreact", "main") == [jobs[0]]
    assert failed_jobs(rows, "intentreact", "opposite") == [jobs[1]]
    assert failed_jobs(rows, "intentreact", "opposite")[0].key == jobs[1].key
