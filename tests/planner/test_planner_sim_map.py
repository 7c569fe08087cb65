"""Map, GT perception and planner on a real simulator teach run (services/sim)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.sparse.csgraph import connected_components
from typer.testing import CliRunner

from intentreact.cli import build_app
from services.perception.config import PerceptionConfig
from services.perception.logic import PerceptionLogic
from services.planner.config import PlannerConfig
from services.planner.logic import PlannerLogic
from services.sim.episodes import make_episodes
from services.sim.scene import STRUCTURE_IDS, generate_scene
from services.sim.traversal import render_traversal
from services.sim.world import Simulator
from shared import keys
from shared.mapfile import load_map
from shared.messages import CameraFrame
from shared.topoplan import adjacency, plan_to_object
from shared.traversal import save_traversal
from tests.planner.test_planner_map import brute_force_delaunay

SEED = 7


@pytest.fixture(scope="module")
def world():
    scene = generate_scene(SEED)
    episode = make_episodes(SEED, "imitate", 1)[0]
    sim = Simulator(scene)
    teach = render_traversal(sim, episode.teach_route)
    yield scene, episode, sim, teach
    sim.close()


@pytest.fixture(scope="module")
def built(world, tmp_path_factory):
    """The map as the CLI builds it from the saved traversal file."""
    _, _, _, teach = world
    d = tmp_path_factory.mktemp("sim")
    trav = save_traversal(d / "teach.npz", teach)
    out = d / "teach.map"
    r = CliRunner().invoke(build_app(), ["map", "build", str(trav), "-o", str(out)])
    assert r.exit_code == 0, r.output
    return str(out), load_map(out)


def test_structure_ids_agree_with_the_builder_default():
    assert set(STRUCTURE_IDS) <= set(range(10))


def test_every_object_seen_has_nodes(world, built):
    _, _, _, teach = world
    _, topo = built
    assert topo.num_images == teach.instances.shape[0] and topo.scene_seed == SEED
    for t in range(topo.num_images):
        ids, counts = np.unique(teach.instances[t], return_counts=True)
        seen = set(ids[(ids >= 10) & (counts >= 20)].tolist())
        assert seen == set(topo.node_instance[topo.node_image == t].tolist()), t
    assert np.unique(topo.node_instance).size >= 5


def test_intra_image_edges_are_delaunay_and_zero_edges_join_one_object(built):
    _, topo = built
    same = topo.node_image[topo.edge_src] == topo.node_image[topo.edge_dst]
    for t in range(topo.num_images):
        nodes = topo.nodes_of_image(t)
        local = {int(n): i for i, n in enumerate(nodes)}
        got = {
            tuple(sorted((local[int(a)], local[int(b)])))
            for a, b in zip(topo.edge_src[same], topo.edge_dst[same], strict=True)
            if int(a) in local
        }
        c = topo.node_center[nodes].astype(np.float64)
        want = (
            brute_force_delaunay(c)
            if len(nodes) > 3
            else set(itertools.combinations(range(len(nodes)), 2))
        )
        assert got == want, t
    zero = topo.edge_weight == 0
    assert not (zero & same).any()
    assert np.all(
        topo.node_instance[topo.edge_src[zero]] == topo.node_instance[topo.edge_dst[zero]]
    )
    adj = adjacency(
        topo.num_nodes, topo.edge_src[zero], topo.edge_dst[zero], np.ones(int(zero.sum()))
    )
    n_comp, labels = connected_components(adj, directed=False)
    assert n_comp == np.unique(topo.node_instance).size
    for inst in np.unique(topo.node_instance):
        assert np.unique(labels[topo.node_instance == inst]).size == 1


def test_nodes_of_one_object_have_equal_distance(built, world):
    _, episode, _, _ = world
    _, topo = built
    plan = plan_to_object(topo, episode.goal_object)
    for inst in np.unique(topo.node_instance):
        d = plan.distance[topo.node_instance == inst]
        assert np.all(d == d[0]), inst


def test_gt_perception_and_planner_on_a_frame_of_the_teach_route(world, built):
    _, episode, sim, teach = world
    path, topo = built
    perception = PerceptionLogic(PerceptionConfig(map_path=path, match_window=3))
    planner = PlannerLogic(PlannerConfig(map_path=path, goal_object=episode.goal_object))
    assert planner.plan is not None, planner.last_error
    checked = 0
    for t in range(0, topo.num_images - 1, 3):
        obs = sim.render(pose=teach.poses[t])  # the robot camera (0.4 m) on the teach route
        frame = CameraFrame(
            depth=obs.depth,
            instances=obs.instances,
            intrinsics=obs.intrinsics,
            camera_height=obs.camera_height,
            pose=tuple(obs.pose),
        )
        ((_, objects),) = perception.handle(keys.FRAME, frame, now=0)
        assert objects.localized_image == t
        near = np.abs(topo.node_image - t) <= 3
        in_map = set(topo.node_instance[near].tolist())
        for inst, nodes in zip(objects.instance_ids, objects.matched_nodes, strict=True):
            assert bool(nodes) == (inst in in_map), (t, inst)
            checked += inst in in_map
        out = dict(planner.handle(keys.OBJECTS, objects, now=0))
        g = out[keys.GUIDANCE]
        assert g.intent_valid and g.subgoal_from in ("matched", "localized")
        assert g.remaining == pytest.approx(planner.plan.distance[g.subgoal_node])
    assert checked >= 5


def test_categories_travel_from_the_sim_to_the_map_and_resolve_a_goal(world, built):
    """The sim's teach run names its instances; the saved traversal and the built map keep
    the names of the objects in the map, so `goal set --category` can resolve them."""
    from services.planner.cli import resolve_goal

    scene, _, _, _ = world
    _, topo = built
    mapped = {int(i) for i in topo.node_instance.tolist() if i >= 10}
    assert mapped and set(topo.categories) == mapped
    assert all(topo.categories[i] == scene.categories[i] for i in mapped)
    counts: dict[str, list[int]] = {}
    for i in sorted(mapped):
        counts.setdefault(topo.categories[i], []).append(i)
    unique = next(c for c, ids in counts.items() if len(ids) == 1)
    assert resolve_goal(topo, None, unique) == counts[unique][0]
    with pytest.raises(ValueError, match="categories there:"):
        resolve_goal(topo, None, "spaceship")
    shared_cat = next((c for c, ids in counts.items() if len(ids) > 1), None)
    if shared_cat is not None:
        with pytest.raises(ValueError, match="choose one with --object"):
            resolve_goal(topo, None, shared_cat)


def test_map_show_draws_the_walls_of_the_scene_version_asked(built, tmp_path):
    path, _ = built
    pngs = []
    for version in ("1", "2"):
        out = tmp_path / f"v{version}.png"
        r = CliRunner().invoke(
            build_app(), ["map", "show", path, "-o", str(out), "--scene-version", version]
        )
        assert r.exit_code == 0, r.output
        pngs.append(out.read_bytes())
    assert pngs[0] != pngs[1]  # another generator, other walls under the same graph
    # without the flag: the generator the map records (its traversal's, version 1 here)
    out = tmp_path / "recorded.png"
    r = CliRunner().invoke(build_app(), ["map", "show", path, "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert out.read_bytes() == pngs[0] and "does not record" not in r.output


def test_the_map_records_the_scene_version_of_its_teach_run(world, built):
    _, _, _, teach = world
    assert teach.scene_version == 1 and built[1].scene_version == 1
