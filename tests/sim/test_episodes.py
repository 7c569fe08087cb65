"""Every task yields valid episodes on 20 consecutive seeds; same seed -> same episodes."""

import numpy as np
import pytest

from services.sim.episodes import MIN_START_GOAL, SHORTCUT_RATIO, TASKS, make_episodes
from services.sim.geodesic import Geodesic, path_length
from services.sim.scene import generate_scene


@pytest.mark.parametrize("seed", range(20))
def test_every_task_valid(seed: int) -> None:
    geo = Geodesic(generate_scene(seed))
    for task in TASKS:
        (ep,) = make_episodes(seed, task, 1, geo)
        assert ep.task == task and ep.scene_seed == seed
        start = ep.start_pose[:2]
        ell = geo.distance_to_object(start, ep.goal_object)
        assert ell >= MIN_START_GOAL and ep.shortest_path_length == pytest.approx(ell)
        assert ep.teach_route.shape[1] == 3 and len(ep.teach_route) > 10
        steps = np.hypot(*np.diff(ep.teach_route[:, :2], axis=0).T)
        assert steps.max() < 0.2  # a continuous route
        if task == "imitate":
            assert np.allclose(ep.teach_route[0, :2], start, atol=0.05)
            assert geo.distance_to_object(ep.teach_route[-1, :2], ep.goal_object) == 0.0
        if task == "shortcut":
            assert path_length(ep.teach_route[:, :2]) >= SHORTCUT_RATIO * ell * 0.97
        if task == "reverse":
            assert np.allclose(ep.teach_route[-1, :2], start, atol=0.05)
            assert geo.distance_to_object(ep.teach_route[0, :2], ep.goal_object) == 0.0
        if task == "alt_goal":
            route_d = [geo.distance_to_object(p, ep.goal_object) for p in ep.teach_route[:, :2]]
            assert min(route_d) > 0.0  # seen, never visited
        if task == "opposite":
            assert abs(ep.heading_offset_deg) in (0.0, 60.0, 120.0, 150.0, 180.0)


def test_same_seed_same_episodes_and_offsets_cycle() -> None:
    a = make_episodes(3, "opposite", 5)
    b = make_episodes(3, "opposite", 5)
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x.start_pose, y.start_pose) and np.array_equal(
            x.teach_route, y.teach_route
        )
        assert x.goal_object == y.goal_object
    assert sorted(abs(e.heading_offset_deg) for e in a) == [0.0, 60.0, 120.0, 150.0, 180.0]


def test_unknown_task_is_named() -> None:
    with pytest.raises(ValueError, match="teleport"):
        make_episodes(0, "teleport", 1)


@pytest.mark.parametrize("seed", [100000, 100001, 100002])
def test_three_episodes_per_scene_have_distinct_goals(seed: int) -> None:
    """The paper's 3 episodes per scene and task: each >= 5 m from its goal, no goal twice,
    and episode 0 is the one a single-episode run gets (committed results keep their rows)."""
    geo = Geodesic(generate_scene(seed))
    for task in ("imitate", "alt_goal", "shortcut", "reverse"):
        eps = make_episodes(seed, task, 3, geo)
        assert [e.index for e in eps] == [0, 1, 2]
        assert len({e.goal_object for e in eps}) == 3, (task, [e.goal_object for e in eps])
        for e in eps:
            assert geo.distance_to_object(e.start_pose[:2], e.goal_object) >= MIN_START_GOAL
        (first,) = make_episodes(seed, task, 1, geo)
        assert first.goal_object == eps[0].goal_object
        assert np.array_equal(first.start_pose, eps[0].start_pose)
