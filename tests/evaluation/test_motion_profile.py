"""Where an episode's steps and metres go, on made-up trajectories with known answers."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from evaluation.motion_profile import profile, summarize

REPO = Path(__file__).resolve().parents[2]


def _episode():
    """4 steps driving 0.5 m/s, 2 turning on the spot left then 2 right, one forward command
    cut to 0, an escape of 2 steps, driving on, and a second escape of 2 steps starting
    0.5 m from the first's start (a repeat)."""
    v = [0.5] * 4 + [0.0] * 4 + [0.0] + [0.4, 0.4] + [0.5] + [0.2] + [0.3]
    w = [0.0] * 4 + [1.0, 1.0, -1.0, -1.0] + [0.02] + [0.0, 0.0] + [0.0] + [0.0] + [0.0]
    reasons = (
        ["free"] * 4
        + ["rotate"] * 2
        + ["turn_in_place"] * 2
        + ["slid+slowed"]
        + ["escape", "escape+slowed"]
        + ["free"]
        + ["escape"]
        + ["escape"]
    )
    xy = [(0.5 * k, 0.0) for k in range(4)] + [(2.0, 0.0)] * 5 + [(2.0, 0.0), (2.1, 0.0)]
    xy += [(2.2, 0.0), (2.5, 0.0), (5.0, 0.0)]
    return v, w, reasons, xy


def test_a_profile_counts_what_it_says():
    p = profile(*_episode(), dt=0.25)
    assert p.steps == 14 and p.still == 5  # the 4 turns and the cut command
    assert p.turning == 4  # the cut step's 0.02 rad/s is no turn
    assert p.cut == 1  # "+slowed" at v = 0; the slowed escape step still drove
    assert p.spun_rad == pytest.approx((4 * 1.0 + 0.02) * 0.25)
    assert p.reversals == 1  # left, left, right, right (the cut step's 0.02 rad/s is no turn)
    # the last two "escape" steps are one run: it starts 0.5 m from the first's start
    assert p.escapes == 2 and p.repeats == 1
    assert p.metres == pytest.approx(
        {
            "free": 0.25 * (4 * 0.5 + 0.5),
            "rotate": 0.0,
            "turn_in_place": 0.0,
            "slid": 0.0,
            "escape": 0.25 * (0.4 + 0.4 + 0.2 + 0.3),
        }
    )


def test_an_escape_far_from_every_earlier_start_is_no_repeat():
    reasons = ["escape", "free", "escape", "free", "escape"]
    xy = [(0.0, 0.0), (0.3, 0.0), (0.5, 0.0), (1.5, 0.0), (3.0, 0.0)]
    p = profile([0.2] * 5, [0.0] * 5, reasons, xy, dt=0.25)
    assert p.escapes == 3 and p.repeats == 1  # 0.5 m from the first: a repeat; 3 m: none
    assert p.still == 0 and p.spun_rad == 0.0 and p.reversals == 0


def test_summaries_are_means_per_episode_and_shares_of_steps():
    a = profile(*_episode(), dt=0.25)
    b = profile([0.5] * 6, [0.0] * 6, ["free"] * 6, [(0.0, 0.0)] * 6, dt=0.25)  # 0.75 m
    s = summarize([a, b])
    assert s["episodes"] == 2 and s["steps"] == 10.0
    assert s["still"] == pytest.approx(5 / 20) and s["cut"] == pytest.approx(1 / 20)
    assert s["turning"] == pytest.approx(4 / 20)
    assert s["escapes"] == 1.0 and s["repeats"] == 0.5
    assert s["metres"]["free"] == pytest.approx((a.metres["free"] + 0.75) / 2)
    assert list(s["metres"])[0] in ("free", "escape")  # most metres first


def test_bad_inputs_are_refused_naming_the_problem():
    v, w, reasons, xy = _episode()
    with pytest.raises(ValueError, match="14 speeds, 13 turn rates"):
        profile(v, w[:-1], reasons, xy, dt=0.25)
    with pytest.raises(ValueError, match="dt=0"):
        profile(v, w, reasons, xy, dt=0.0)
    with pytest.raises(ValueError, match="no episodes"):
        summarize([])


def test_the_script_prints_one_line_per_method_and_outcome_and_draws_them(tmp_path):
    sys.path.insert(0, str(REPO / "bench"))
    from motion_profile import groups, table

    p = profile(*_episode(), dt=0.25).__dict__
    rows = [
        {"method": "intentreact", "row": {"success": True, "shortest": 3.0}, "profile": p},
        {"method": "intentreact", "row": {"success": False, "shortest": 5.0}, "profile": p},
        {"method": "tango", "row": {"success": True, "shortest": 3.0}, "profile": p},
    ]
    summaries = groups(rows)
    lines = table(summaries)
    assert len(lines) == 2 + 3
    assert lines[2].startswith("| intentreact | success | 1 | 14 | 36 % | 29 % | 7.1 % |")
    assert "| 0.95 / 3.00 |" in lines[2]  # metres commanded: free 0.625 + escape 0.325
    assert lines[4].startswith("| tango | success |")
    from motion_profile import plot

    png = plot(summaries, tmp_path / "profile.png")
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
