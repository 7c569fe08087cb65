"""Intent angle, sub-goal choice and the planner logic on a synthetic map."""

from __future__ import annotations

import math

import msgpack
import numpy as np
import pytest

from services.planner.builder import build_map
from services.planner.config import PlannerConfig
from services.planner.guidance import frame_guidance
from services.planner.logic import PlannerLogic
from services.planner.synthetic import corridor_traversal
from shared import keys
from shared.geometry import bearing
from shared.geometry import heading_robot_to_world as robot_to_world
from shared.geometry import heading_world_to_robot as world_to_robot
from shared.geometry import wrap_angle as wrap
from shared.mapfile import save_map
from shared.messages import Goal, Guidance, Intent, PerceptionObjects
from shared.topoplan import NO_NODE, plan_to_object


@pytest.mark.parametrize(
    ("dx", "dy", "yaw", "want_deg"),
    [
        (1, 1, 0.0, 45),
        (-1, 1, 0.0, 135),
        (-1, -1, 0.0, -135),
        (1, -1, 0.0, -45),
        (1, 1, math.pi / 2, -45),  # robot facing +y: target at world 45° is 45° to its right
        (-1, -1, math.pi, 45),
        (-1, 0.0, 0.0, -180),  # straight behind wraps to -pi
        (0.0, -1, -math.pi / 2, 0),
    ],
)
def test_phi_in_all_four_quadrants(dx, dy, yaw, want_deg):
    pose = (2.0, -3.0, yaw)
    got = bearing(pose, 2.0 + dx, -3.0 + dy)
    assert math.degrees(got) == pytest.approx(want_deg)
    assert -math.pi <= got < math.pi


def test_frame_conversions_round_trip():
    pose = (0.0, 0.0, 2.5)
    for a in np.linspace(-3, 3, 13):
        assert wrap(robot_to_world(world_to_robot(a, pose), pose) - a) == pytest.approx(
            0.0, abs=1e-12
        )
    assert world_to_robot(math.pi / 2, (0, 0, math.pi / 2)) == 0.0


@pytest.fixture(scope="module")
def teach():
    return corridor_traversal(steps=12, objects_per_side=8, seed=5)


@pytest.fixture(scope="module")
def topo(teach):
    return build_map(teach)


@pytest.fixture
def map_file(tmp_path, topo):
    return str(save_map(topo, tmp_path / "corridor.map"))


GOAL = 25  # the last object on the left, far end of the corridor


def objects_msg(topo, image: int, pose=None, only=None) -> PerceptionObjects:
    """A perception message that matched every node of one map image (GT ids)."""
    nodes = topo.nodes_of_image(image)
    ids = [int(topo.node_instance[n]) for n in nodes]
    matched = [[int(n)] for n in nodes]
    if only is not None:
        ids, matched = ids[:only], matched[:only]
    return PerceptionObjects(
        instances=np.zeros((60, 80), np.int32),
        instance_ids=ids,
        matched_nodes=matched,
        pose=tuple(topo.image_poses[image]) if pose is None else pose,
        localized_image=image,
        localized_images=[image],
    )


def test_subgoal_is_argmin_and_intent_points_at_two_hop(topo):
    plan = plan_to_object(topo, GOAL)
    obj = objects_msg(topo, 2)
    g = frame_guidance(topo, plan, obj.matched_nodes, [2], obj.pose, outlier=1e3)
    d = [plan.distance[m[0]] for m in obj.matched_nodes]
    assert g.distances == pytest.approx(d)
    assert g.subgoal_node == obj.matched_nodes[int(np.argmin(d))][0]
    assert g.subgoal_from == "matched" and g.intent_valid
    assert plan.distance[g.next_node] < plan.distance[g.subgoal_node]
    x, y = topo.node_point[g.next_node, :2]
    assert g.angle == pytest.approx(bearing(obj.pose, x, y))
    assert g.remaining == pytest.approx(plan.distance[g.subgoal_node])


def test_bias_rotates_the_intent(topo):
    plan = plan_to_object(topo, GOAL)
    obj = objects_msg(topo, 2)
    base = frame_guidance(topo, plan, obj.matched_nodes, [2], obj.pose, 1e3)
    biased = frame_guidance(
        topo, plan, obj.matched_nodes, [2], obj.pose, 1e3, bias=math.radians(20)
    )
    assert wrap(biased.angle - base.angle) == pytest.approx(math.radians(20))


def test_nothing_matched_falls_back_to_the_localized_image(topo):
    plan = plan_to_object(topo, GOAL)
    g = frame_guidance(topo, plan, [[], []], [3], (0.0, 0.0, math.pi), 1e3)
    assert g.distances == [1e3, 1e3]
    assert g.subgoal_from == "localized" and g.intent_valid
    assert topo.node_image[g.subgoal_node] == 3
    # Facing backwards, the route ahead (+x) is behind the robot: |phi| > 90°.
    assert abs(g.angle) > math.pi / 2
    none = frame_guidance(topo, plan, [[]], [], (0.0, 0.0, 0.0), 1e3)
    assert (none.subgoal_from, none.intent_valid, none.subgoal_node) == ("none", False, NO_NODE)


def test_unreachable_goal_gives_outliers_and_no_intent():
    # Two components: nodes 0-1 (object 10, 11) and nodes 2-3 (objects 12, 13).
    from shared.topomap import PackedMasks, TopoMap

    m = np.zeros((4, 4), bool)
    m[1, 1] = True
    topo = TopoMap(
        node_image=np.array([0, 0, 1, 1], np.int32),
        node_instance=np.array([10, 11, 12, 13], np.int32),
        node_point=np.array([[0, 0, 0], [1, 0, 0], [5, 0, 0], [6, 0, 0]], float),
        node_center=np.zeros((4, 2), np.float32),
        node_area=np.ones(4, np.int32),
        masks=PackedMasks.pack([m] * 4),
        edge_src=np.array([0, 2], np.int32),
        edge_dst=np.array([1, 3], np.int32),
        edge_weight=np.array([1.0, 1.0]),
        image_poses=np.zeros((2, 3)),
        image_shape=(4, 4),
        intrinsics=(1.0, 1.0, 2.0, 2.0),
        camera_height=1.0,
        scene_seed=0,
    )
    plan = plan_to_object(topo, 13)
    g = frame_guidance(topo, plan, [[0], [1]], [], (0.0, 0.0, 0.0), outlier=99.0)
    assert g.distances == [99.0, 99.0]
    assert not g.intent_valid and g.subgoal_from == "none"
    # Localised in image 0 (unreachable): the fallback widens to image 1 only when allowed.
    assert frame_guidance(topo, plan, [[0]], [0], (0, 0, 0), 99.0, widen=0).subgoal_from == "none"
    wide = frame_guidance(topo, plan, [[0]], [0], (0, 0, 0), 99.0, widen=1)
    assert (wide.subgoal_from, wide.subgoal_node) == ("localized", 3)  # the goal node itself
    g2 = frame_guidance(topo, plan, [[0], [2]], [0], (0.0, 0.0, 0.0), outlier=99.0)
    assert g2.distances == [99.0, 1.0] and g2.subgoal_node == 2 and g2.next_node == 3


def planner(map_path=None, goal=None, **kw) -> PlannerLogic:
    return PlannerLogic(PlannerConfig(map_path=map_path, goal_object=goal, **kw))


def by_key(out):
    return {k: m for k, m in out}


def test_logic_publishes_guidance_and_both_intents(topo, map_file):
    lg = planner(map_file, GOAL)
    obj = objects_msg(topo, 4)
    obj.seq, obj.stamp = 77, 123.0
    out = by_key(lg.handle(keys.OBJECTS, obj, now=123.1))
    g, pi, gi = out[keys.GUIDANCE], out[keys.intent("planner")], out[keys.intent("goal")]
    assert isinstance(g, Guidance) and g.intent_valid and g.subgoal_from == "matched"
    assert (g.seq, g.stamp, pi.seq, gi.stamp) == (77, 123.0, 77, 123.0)
    assert isinstance(pi, Intent) and pi.source == "planner" and pi.frame == "robot"
    assert pi.vector == pytest.approx(g.intent)
    assert g.intent == pytest.approx((math.cos(pi.angle), math.sin(pi.angle)))
    # The goal object is ahead along +x on the left: goal intent is forward-left.
    assert gi.source == "goal" and 0 < gi.angle < math.pi / 2
    assert g.max_distance > 0 and g.goal_object == GOAL
    # Cached: the same goal again does not rerun Dijkstra (same Plan object).
    plan = lg.plan
    lg.handle(keys.GOAL, Goal(object_id=GOAL, map_path=map_file), now=0)
    assert lg.plan is plan


def test_goal_message_switches_goal_and_hot_reloads_map(tmp_path, topo, teach, map_file):
    lg = planner(map_file, GOAL)
    first = lg.plan
    lg.handle(keys.GOAL, Goal(object_id=10), now=0)
    assert lg.plan is not first and lg.plan.goal_object == 10
    other = str(
        save_map(
            build_map(corridor_traversal(steps=6, objects_per_side=4, seed=9)), tmp_path / "b.map"
        )
    )
    lg.handle(keys.GOAL, Goal(object_id=11, map_path=other), now=0)
    assert lg.topo.num_nodes != topo.num_nodes and lg.plan.goal_object == 11


def test_goal_not_in_map_is_named_and_answered_safely(topo, map_file, caplog):
    lg = planner(map_file, GOAL)
    with caplog.at_level("ERROR"):
        lg.handle(keys.GOAL, Goal(object_id=4242), now=0)
    assert "goal object 4242 is not in map" in lg.last_error and "corridor.map" in lg.last_error
    assert "4242" in caplog.text
    out = by_key(lg.handle(keys.OBJECTS, objects_msg(topo, 2), now=0))
    g = out[keys.GUIDANCE]
    assert not g.intent_valid and g.subgoal_from == "none"
    assert set(g.distances) == {lg.cfg.outlier}
    assert keys.intent("planner") not in out
    # A good goal afterwards recovers.
    lg.handle(keys.GOAL, Goal(object_id=GOAL), now=0)
    assert by_key(lg.handle(keys.OBJECTS, objects_msg(topo, 2), now=0))[keys.GUIDANCE].intent_valid


@pytest.mark.parametrize("damage", ["truncate", "version"])
def test_bad_map_file_is_named_and_answered_safely(tmp_path, topo, damage):
    path = save_map(topo, tmp_path / f"{damage}.map")
    if damage == "truncate":
        path.write_bytes(path.read_bytes()[:500])
    else:
        doc = msgpack.unpackb(path.read_bytes())
        doc["version"] = 0
        path.write_bytes(msgpack.packb(doc))
    lg = planner(str(path), GOAL)
    assert f"{damage}.map" in lg.last_error
    g = by_key(lg.handle(keys.OBJECTS, objects_msg(topo, 2), now=0))[keys.GUIDANCE]
    assert not g.intent_valid and g.distances == [lg.cfg.outlier] * len(g.instance_ids)


def test_matched_node_out_of_range_is_ignored(topo, map_file):
    lg = planner(map_file, GOAL)
    obj = objects_msg(topo, 2)
    obj.matched_nodes[0] = [10**6]
    g = by_key(lg.handle(keys.OBJECTS, obj, now=0))[keys.GUIDANCE]
    assert g.distances[0] == lg.cfg.outlier and g.intent_valid


def test_route_intent_moves_the_two_hop_point_onto_the_teach_run(topo):
    """intent_target="route": the bearing to the teach camera position, 1-3 lookaheads away
    and within the window of the localised image, nearest the 2-hop node and nearer it than
    the robot; the node itself when no such position exists."""
    plan = plan_to_object(topo, GOAL)
    obj = objects_msg(topo, 2)
    node = frame_guidance(topo, plan, obj.matched_nodes, [2], obj.pose, 1e3)
    g = frame_guidance(
        topo, plan, obj.matched_nodes, [2], obj.pose, 1e3, target="route", lookahead=1.0
    )
    aim = topo.node_point[node.next_node, :2]
    xy = topo.image_poses[:, :2]
    r = np.hypot(*(xy - np.asarray(obj.pose[:2])).T)
    gap = np.hypot(*(xy - aim).T)
    robot_gap = np.hypot(*(aim - np.asarray(obj.pose[:2])))
    ring = [i for i in range(min(13, topo.num_images)) if 1 <= r[i] <= 3 and gap[i] < robot_gap]
    want = min(ring, key=lambda i: gap[i])
    assert want > 2  # ahead, down the corridor
    assert g.angle == pytest.approx(bearing(obj.pose, *xy[want]))
    assert g.angle != pytest.approx(node.angle)  # the control: the paper's target differs
    # no teach position that far: the 2-hop node, as the paper's intent
    near = frame_guidance(
        topo, plan, obj.matched_nodes, [2], obj.pose, 1e3, target="route", lookahead=1e6
    )
    assert near.angle == pytest.approx(node.angle)
