"""The viz logic without Zenoh or a server: stack messages in, Foxglove messages out, each
decoded through its own protobuf schema and checked for what it must show."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from services.viz import draw
from services.viz import synthetic as syn
from services.viz.config import VizConfig
from services.viz.logic import (
    BEV_GRID,
    BEV_IMAGE,
    CAMERA,
    COSTMAP,
    GRAPH,
    INTENT,
    PATH,
    POSE,
    STATUS,
    TF,
    TOPICS,
    TRAJECTORY,
    WAYPOINTS,
    ListSink,
    Throttle,
    VizLogic,
)
from shared import codec, keys
from shared.bev import OBSTACLE
from shared.service import ServiceCore
from tests.viz.foxglove_client import decode

T0 = 1_700_000_000.0
POSE0 = (1.0, 2.0, 0.5)


@pytest.fixture
def map_path(tmp_path):
    return str(syn.write_map(tmp_path / "tiny.irmap"))


def _feed(logic: VizLogic, n: int = 3, subgoal: int = 1) -> None:
    for i in range(n):
        t = T0 + 0.1 * i
        pose = (POSE0[0] + 0.1 * i, POSE0[1], POSE0[2])
        logic.handle(keys.FRAME, syn.frame(i, t, pose), t)
        logic.handle(keys.GUIDANCE, syn.guidance(i, t, subgoal=subgoal), t)
        logic.handle(keys.WAYPOINTS, syn.waypoints(i, t), t)
        logic.handle(keys.CMD, syn.command(i, t), t)


def test_every_topic_from_one_run_of_the_loop(map_path):
    sink = ListSink()
    logic = VizLogic(VizConfig(), sink)
    logic.handle(keys.GOAL, syn.goal(T0, map_path), T0)
    _feed(logic)
    assert sink.topics() == set(TOPICS)
    for r in sink.records:
        decode(r.message)  # every message encodes and parses with its advertised schema
    assert logic.stats_extra()["published"][CAMERA] == 3


def test_frames_pose_and_camera(map_path):
    sink = ListSink()
    _feed(VizLogic(VizConfig(), sink), n=1)
    tf = decode(sink.last(TF))
    world_robot, robot_camera = tf.transforms
    assert (world_robot.parent_frame_id, world_robot.child_frame_id) == ("world", "robot")
    assert (world_robot.translation.x, world_robot.translation.y) == POSE0[:2]
    assert 2 * math.atan2(world_robot.rotation.z, world_robot.rotation.w) == pytest.approx(0.5)
    assert robot_camera.child_frame_id == "camera"
    assert robot_camera.translation.z == pytest.approx(0.4)
    assert world_robot.timestamp.seconds == int(T0)
    pose = decode(sink.last(POSE))
    assert (pose.frame_id, pose.pose.position.x) == ("world", POSE0[0])
    img = decode(sink.last(CAMERA))
    assert (img.format, img.frame_id) == ("jpeg", "camera")
    rgb = cv2.imdecode(np.frombuffer(img.data, np.uint8), cv2.IMREAD_COLOR)
    assert rgb.shape == (240, 320, 3)


def test_a_frame_without_truth_still_shows_the_camera():
    """A camera without a pose (estimated perception): the image and calibration are drawn,
    no transform or pose is invented."""
    sink = ListSink()
    logic = VizLogic(VizConfig(), sink)
    f = syn.frame(0, T0, POSE0)
    f.pose, f.instances = None, None
    logic.handle(keys.FRAME, f, T0)
    assert CAMERA in sink.topics() and not {TF, POSE} & sink.topics()
    img = decode(sink.last(CAMERA))
    assert img.frame_id == "camera"


def test_costmap_colours_follow_topological_distance():
    sink = ListSink()
    _feed(VizLogic(VizConfig(costmap_scale=1), sink), n=1)
    msg = decode(sink.last(COSTMAP))
    assert msg.format == "png"
    bgr = cv2.imdecode(np.frombuffer(msg.data, np.uint8), cv2.IMREAD_COLOR)
    rgb = bgr[..., ::-1]
    g = syn.guidance(0, T0)
    assert rgb.shape[:2] == g.instances.shape

    def colour_of(inst_id: int) -> tuple[int, ...]:
        ys, xs = np.nonzero(g.instances == inst_id)
        return tuple(int(v) for v in rgb[ys[0], xs[0]])

    goal = colour_of(syn.GOAL_OBJECT)  # distance 0: the brightest end of the ramp
    assert goal == tuple(int(v) for v in draw.instance_colours([0.0, 1.0], 1000.0)[0])
    assert colour_of(1) == draw.OUTLIER_RGB  # the floor is an outlier
    far = colour_of(syn.OBJECTS[0])  # the farthest valid instance: the dark end
    assert sum(far) < sum(goal)


def test_normalise_handles_outliers_and_equal_distances():
    norm, valid = draw.normalise([5.0, 3.0, 1000.0, float("inf"), 7.0], 1000.0)
    assert valid.tolist() == [True, True, False, False, True]
    np.testing.assert_allclose(norm[valid], [0.5, 0.0, 1.0])
    norm, valid = draw.normalise([2.0, 2.0], 1000.0)
    assert norm.tolist() == [0.0, 0.0] and valid.all()


def test_bev_grid_puts_cells_where_they_are_in_the_robot_frame():
    sink = ListSink()
    _feed(VizLogic(VizConfig(), sink), n=1)
    grid = decode(sink.last(BEV_GRID))
    rows, cols = syn.BEV_SHAPE  # 45 x 60 cells of 0.1 m: 4.5 m deep, 6 m wide
    assert grid.frame_id == "robot" and grid.column_count == rows
    assert grid.cell_size.x == pytest.approx(0.1)
    assert (grid.pose.position.x, grid.pose.position.y) == (-0.5, -3.0)
    assert {f.name for f in grid.fields} == {"red", "green", "blue", "alpha"}
    cells = np.frombuffer(grid.data, np.uint8).reshape(cols, rows, 4)
    # The obstacle block of synthetic.bev() (rows 11-12, cols 22-23) lies at x = 4 - 1.15
    # = 2.85 m ahead, y = 3 - 2.25 = 0.75 m left: grid column 33, grid row 37.
    assert tuple(cells[37, 33]) == tuple(draw.BEV_RGBA[OBSTACLE])
    assert tuple(cells[0, 0]) != tuple(draw.BEV_RGBA[OBSTACLE])
    img = decode(sink.last(BEV_IMAGE))
    bev = cv2.imdecode(np.frombuffer(img.data, np.uint8), cv2.IMREAD_COLOR)
    assert bev.shape[:2] == (rows * 4, cols * 4)
    u, v = draw.BevGeometry(4.0, 0.5, 3.0).pixel(1.9, 0.1, rows, 4)  # refined waypoint ring
    assert tuple(int(c) for c in bev[v, u + 5, ::-1]) == draw.REFINED_RGB


def test_waypoints_intent_and_status():
    sink = ListSink()
    _feed(VizLogic(VizConfig(), sink), n=1)
    updates = [decode(r.message) for r in sink.records if r.topic == WAYPOINTS]
    by_id = {e.id: e for u in updates for e in u.entities}
    predicted, executed = by_id["predicted"], by_id["executed"]
    assert predicted.frame_id == "robot" and len(predicted.lines[0].points) == 11
    wp = syn.waypoints(0, T0).waypoints
    assert predicted.lines[0].points[-1].x == pytest.approx(float(wp[-1, 0]), abs=1e-6)
    raw, refined = executed.spheres
    assert (raw.pose.position.x, refined.pose.position.x) == (2.0, 1.9)
    arrow = decode(sink.last(INTENT)).entities[0].arrows[0]
    q = arrow.pose.orientation
    assert 2 * math.atan2(q.z, q.w) == pytest.approx(0.3)
    status = sink.last(STATUS)
    assert status["v"] == 0.4 and status["intent_source"] == "planner"
    assert status["age_ms"] == 0.0  # fed at its own stamp
    logic = VizLogic(VizConfig(), sink)
    logic.handle(keys.CMD, syn.command(1, 9.75), 1e9 + 5)  # lock-step: simulated stamps
    assert sink.last(STATUS)["age_ms"] is None
    assert status["intent_deg"] == pytest.approx(math.degrees(0.3))


def test_graph_and_planned_path(map_path):
    sink = ListSink()
    logic = VizLogic(VizConfig(map_path=map_path), sink)
    logic.tick(T0)  # the configured map is drawn without any Goal
    graph = decode(sink.last(GRAPH)).entities[0]
    topo = syn.tiny_map()
    assert graph.frame_id == "world" and len(graph.spheres) == topo.num_nodes
    assert sum(len(line.indices) for line in graph.lines) == 2 * topo.edge_src.size
    _feed(logic, n=1, subgoal=1)  # the planner's goal object arrives with the guidance
    path = decode(sink.last(PATH)).entities[0]
    # node 1 (object 11, image 0) -> 2 -> 3 (object 13, the goal, in image 0)
    assert logic.path == [1, 2, 3]
    pts = [(p.x, p.y) for p in path.lines[0].points]
    assert pts == [tuple(topo.node_point[n, :2]) for n in (1, 2, 3)]
    assert len(path.spheres) == 3 + 1  # the goal object's nodes + the subgoal
    n_path = sum(r.topic == PATH for r in sink.records)
    _feed(logic, n=1, subgoal=1)  # same subgoal: the path is not re-sent
    assert sum(r.topic == PATH for r in sink.records) == n_path
    logic.tick(T0 + 10)  # the graph period passed: graph and path again for late viewers
    assert sink.records[-1].topic == PATH and sink.records[-2].topic == GRAPH


def test_map_problems_are_rejected_once_and_the_service_goes_on(tmp_path, caplog):
    cfg = VizConfig(max_age_s=0)
    sink = ListSink()
    core = ServiceCore("viz", cfg, VizLogic(cfg, sink))
    for _ in range(3):
        payload = codec.encode(syn.goal(T0, str(tmp_path / "missing.irmap"), robot_id="robot0"))
        assert core.on_payload(keys.GOAL, payload, T0) == []
    assert core.counters.rejected == {"map_error": 3}
    assert sum("rejected=map_error" in r.message for r in caplog.records) == 1
    core.on_payload(keys.FRAME, b"\x00garbage", T0)  # malformed: counted, dropped
    assert sum(core.counters.rejected.values()) == 4
    payload = codec.encode(syn.frame(1, T0, POSE0, robot_id="robot0"))
    core.on_payload(keys.FRAME, payload, T0)
    assert CAMERA in sink.topics()
    # a goal the map does not hold: the graph is shown, the path is empty
    logic = VizLogic(VizConfig(), ListSink())
    logic.handle(keys.GOAL, syn.goal(T0, str(syn.write_map(tmp_path / "m.irmap"))), T0)
    logic.goal_object = 99
    logic.subgoal = 0
    assert decode(logic._path_records(T0, T0)[0].message).entities[0].lines == []
    assert "goal object 99" in logic.map_error


def test_throttle_one_update_per_frame_and_rate_caps():
    th = Throttle(max_hz=10.0, repeat_hz=2.0)
    assert th.allow("cmd", 1, 0.0)
    assert not th.allow("cmd", 1, 0.05)  # the same frame again (safety ticks at 20 Hz)
    assert th.allow("cmd", 2, 0.05)  # a new frame a little early: jitter passes...
    assert not th.allow("cmd", 3, 0.06)  # ...but not a burst faster than 10 Hz
    assert th.allow("cmd", 3, 0.4)
    assert not th.allow("cmd", 3, 0.6)  # a repeated seq (watchdog stops) at 2 Hz
    assert th.allow("cmd", 3, 0.91)
    assert th.allow("frame", 7, 0.6)  # kinds are independent
    assert th.allow("cmd", 3, -5.0)  # a clock step back (lock-step reset) passes
    # a camera at exactly the cap with +-40 % jitter loses no frame; one at twice it, half
    th2 = Throttle(max_hz=10.0, repeat_hz=2.0)
    times = 0.1 * np.arange(200) + np.where(np.arange(200) % 2, 0.04, -0.04)
    assert all(th2.allow("frame", i, float(t)) for i, t in enumerate(times))
    th3 = Throttle(max_hz=10.0, repeat_hz=2.0)
    passed = sum(th3.allow("frame", i, 0.05 * i) for i in range(200))
    assert 99 <= passed <= 102


def test_topics_nobody_takes_are_not_drawn():
    class Picky(ListSink):
        def wants(self, topic: str) -> bool:
            return topic == TF

    sink = Picky()
    _feed(VizLogic(VizConfig(), sink), n=2)
    assert sink.topics() == {TF}


def test_trajectory_restarts_with_each_episode():
    sink = ListSink()
    logic = VizLogic(VizConfig(trajectory_hz=1000.0, trajectory_min_step=0.0), sink)
    for i in range(4):
        logic.handle(keys.FRAME, syn.frame(i, T0 + i, (0.5 * i, 0.0, 0.0)), T0 + i)
    line = decode(sink.last(TRAJECTORY)).entities[0].lines[0]
    assert [p.x for p in line.points] == [0.0, 0.5, 1.0, 1.5]
    f = syn.frame(9, T0 + 9, (5.0, 5.0, 0.0))
    f.episode_id = "next"
    logic.handle(keys.FRAME, f, T0 + 9)
    assert len(decode(sink.last(TRAJECTORY)).entities[0].lines[0].points) == 1


def test_viz_inputs_are_all_produced_by_the_stack():
    """Against the README's dataflow (tests/test_dataflow.py keeps it equal to the graph of
    every service's build(), which takes seconds to import): every viz input has a producer
    of the same message type, so adding the viz to the graph keeps it closed."""
    import re

    from intentreact.graph import README, readme_block
    from shared.dataflow import Node, check

    produced: dict[str, dict[str, str]] = {}
    for producer, key, cls in re.findall(
        r"^(\S+)\s+--(\S+) \[(\w+)\]", readme_block(README.read_text()), re.M
    ):
        produced.setdefault(producer, {})[key] = cls
    nodes = [Node(p, {}, outputs) for p, outputs in produced.items()]
    assert check([*nodes, Node.of("viz", VizLogic(VizConfig()))]) == []


def test_viz_host_imports_no_other_service_or_heavy_package():
    import subprocess
    import sys

    code = "import sys, services.viz.__main__, services.viz.sink; print('\\n'.join(sys.modules))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    loaded = set(r.stdout.split())
    assert not {m for m in loaded if m.split(".")[0] in ("torch", "mujoco", "matplotlib")}
    others = {m.split(".")[1] for m in loaded if m.startswith("services.") and m.count(".") >= 1}
    assert others == {"viz"}, others
