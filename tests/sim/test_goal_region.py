"""The goal region ("within 1 m of the goal") never reaches through a wall, and every task's
teach run images its goal so the planner can plan to it."""

import pytest

from services.sim.episodes import make_episodes
from services.sim.geodesic import Geodesic
from services.sim.scene import generate_scene
from services.sim.shapes import Box2, Geom, Room, Scene, SceneObject
from services.sim.traversal import GLANCE_MIN_PIXELS, render_traversal
from services.sim.world import Simulator


def two_rooms_with_a_cabinet_on_the_wall() -> Scene:
    t = 0.1
    walls = [
        Box2(-t, -t, 6 + t, 0),
        Box2(-t, 3, 6 + t, 3 + t),
        Box2(-t, -t, 0, 3 + t),
        Box2(6, -t, 6 + t, 3 + t),
        Box2(3 - t / 2, 0, 3 + t / 2, 3),
    ]  # divider at x = 3
    cab = SceneObject(
        10,
        "cabinet",
        (2.7, 1.5),
        (0.5, 0.6, 1.0),
        0.0,
        (Geom("box", (2.7, 1.5, 0.5), (0.25, 0.3, 0.5), (0.5, 0.3, 0.2, 1)),),
    )
    return Scene(
        seed=-2,
        bounds=Box2(-t, -t, 6 + t, 3 + t),
        walls=walls,
        doors=[],
        rooms=[Room("a", Box2(0, 0, 3, 3)), Room("b", Box2(3, 0, 6, 3))],
        objects=[cab],
    )


def test_goal_region_stays_on_the_objects_side_of_a_wall():
    geo = Geodesic(two_rooms_with_a_cabinet_on_the_wall())
    xy = geo.xy_of(geo.goal_region(10))
    assert len(xy) > 50
    assert xy[:, 0].max() < 3.0  # nothing in room b, 0.35 m away through the divider
    assert xy[:, 0].min() >= 2.45 - 1.0 - 0.05


@pytest.mark.parametrize("seed", [100003, 100007])  # seeds whose goals stand against a wall
def test_every_task_teach_run_images_its_goal(seed):
    scene = generate_scene(seed)
    geo, sim = Geodesic(scene), Simulator(scene)
    try:
        for task in ("imitate", "alt_goal", "shortcut", "reverse"):
            ep = make_episodes(seed, task, 1, geo)[0]
            trav = render_traversal(
                sim, ep.teach_route, look_at=ep.goal_xy, look_object=ep.goal_object
            )
            px = (trav.instances == ep.goal_object).sum(axis=(1, 2)).max()
            assert px >= GLANCE_MIN_PIXELS, (task, int(px))
    finally:
        sim.close()
