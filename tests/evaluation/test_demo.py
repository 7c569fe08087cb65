"""The main job (`make demo`) end to end: scene, teach run and map built, router, the four
services and the simulator started as processes, one real-time Opposite-180 episode on the
HM3D-like scenes with their weights, and its result and pictures written."""

from __future__ import annotations

import json

import pytest

from evaluation.demo import run_demo


@pytest.mark.timeout(400)
def test_demo_drives_its_episode_and_writes_its_outputs(tmp_path):
    result = run_demo(100008, 180.0, tmp_path, timeout_s=150.0)
    assert json.loads((tmp_path / "result.json").read_text())["steps"] == result["steps"]
    for name in ("trajectory.png", "run.gif", "services.log"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert result["steps"] > 0 and result["collisions"] == 0
    # facing away from the goal, the robot must still close most of the distance to it
    assert result["final_distance_m"] < 0.5 * result["shortest_m"], result
    assert (tmp_path / "maps" / "v2-100008-imitate-0.irmap").is_file()  # the version-2 map


def test_demo_refuses_a_baseline_without_a_network(tmp_path):
    with pytest.raises(SystemExit, match="robohop"):
        run_demo(100008, 180.0, tmp_path, method_name="robohop")
