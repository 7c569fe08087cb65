"""GT perception: localisation, matching of every visible in-map object, downsampling."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.config import PerceptionConfig
from services.perception.localize import most_shared_image, nearest_image
from services.perception.logic import PerceptionLogic
from services.perception.matching import downsample_nearest
from services.planner.builder import build_map
from services.planner.synthetic import corridor_traversal, render
from shared import keys
from shared.mapfile import save_map
from shared.messages import CameraFrame, Goal, PerceptionObjects


@pytest.fixture(scope="module")
def teach():
    return corridor_traversal(steps=12, objects_per_side=8, seed=11)


@pytest.fixture(scope="module")
def map_file(tmp_path_factory, teach):
    return str(save_map(build_map(teach), tmp_path_factory.mktemp("map") / "teach.map"))


def frame_at(teach, pose, camera_height=0.4) -> CameraFrame:
    inst, depth = render(teach.objects, np.asarray(pose), teach.intrinsics, camera_height)
    return CameraFrame(
        depth=depth,
        instances=inst,
        intrinsics=tuple(teach.intrinsics),
        camera_height=camera_height,
        pose=tuple(pose),
        seq=5,
    )


def test_downsample_equals_the_documented_slice():
    img = np.arange(240 * 320, dtype=np.int32).reshape(240, 320)
    np.testing.assert_array_equal(downsample_nearest(img, (60, 80)), img[2::4, 2::4])
    assert (
        downsample_nearest(np.arange(12).reshape(3, 4), (3, 4)).tolist()
        == np.arange(12).reshape(3, 4).tolist()
    )


def test_position_localiser_ignores_heading(map_file, teach):
    """GT-PR as ObjectReact: facing backwards at a map pose still localises to that image."""
    lg = PerceptionLogic(PerceptionConfig(map_path=map_file, localize="position"))
    pose = teach.poses[4].copy()
    pose[2] += np.pi
    ((_, obj),) = lg.handle(keys.FRAME, frame_at(teach, pose), now=0)
    assert obj.localized_image == 4
    assert nearest_image(np.array([[0, 0, np.pi], [0.3, 0, 0]]), (0.05, 0, 0), 0.0) == 0


def test_nearest_image_uses_position_and_heading():
    poses = np.array([[0, 0, 0], [1, 0, 0], [1, 0, np.pi], [2, 0, 0]], float)
    assert nearest_image(poses, (1.1, 0.0, 0.1), 0.5) == 1
    assert nearest_image(poses, (1.1, 0.0, 3.0), 0.5) == 2
    assert nearest_image(poses, (1.1, 0.0, 3.0), 0.0) in (1, 2)


@pytest.mark.parametrize("mode", ["position", "pose", "shared"])
@pytest.mark.parametrize("step", [0, 5, 9])
def test_every_visible_in_map_object_is_matched_on_the_teach_route(teach, map_file, mode, step):
    lg = PerceptionLogic(PerceptionConfig(map_path=map_file, localize=mode, match_window=4))
    # Half-way between two map images, at the robot's lower camera.
    pose = (teach.poses[step] + teach.poses[step + 1]) / 2
    ((key, obj),) = lg.handle(keys.FRAME, frame_at(teach, pose), now=0)
    assert key == keys.OBJECTS and isinstance(obj, PerceptionObjects)
    assert obj.instances.shape == (60, 80) and obj.seq == 5
    assert obj.localized_image in (step, step + 1) and obj.localized_images == [obj.localized_image]
    # In the map near here: seen by a map image within the matching window.
    near = np.abs(lg.topo.node_image - obj.localized_image) <= 4
    in_map = set(lg.topo.node_instance[near].tolist())
    visible = [i for i in obj.instance_ids if i in in_map]
    assert len(visible) >= 3
    assert set(obj.instance_ids) == set(np.unique(obj.instances).tolist()) - set(range(10))
    for inst, nodes in zip(obj.instance_ids, obj.matched_nodes, strict=True):
        assert bool(nodes) == (inst in in_map), f"visible object {inst}: matched {nodes}"
        assert all(lg.topo.node_instance[n] == inst for n in nodes)
        assert all(abs(lg.topo.node_image[n] - obj.localized_image) <= 4 for n in nodes)


def test_a_wide_window_matches_every_visible_object_the_map_has(teach, map_file):
    lg = PerceptionLogic(PerceptionConfig(map_path=map_file, match_window=1000))
    ((_, obj),) = lg.handle(keys.FRAME, frame_at(teach, teach.poses[1]), now=0)
    in_map = set(lg.topo.node_instance.tolist())
    for inst, nodes in zip(obj.instance_ids, obj.matched_nodes, strict=True):
        assert sorted(nodes) == sorted(np.flatnonzero(lg.topo.node_instance == inst).tolist())
        assert bool(nodes) == (inst in in_map)


def test_shared_localisation_picks_the_image_with_most_common_instances(teach, map_file):
    lg = PerceptionLogic(PerceptionConfig(map_path=map_file))
    ids = lg.topo.node_instance[lg.topo.nodes_of_image(7)].tolist()
    # The pose says image 0, but the instances are those of image 7.
    got = most_shared_image(lg.topo, ids, teach.poses[0], 0.5)
    counts = [
        len(set(ids) & set(lg.topo.node_instance[lg.topo.nodes_of_image(t)].tolist()))
        for t in range(lg.topo.num_images)
    ]
    assert counts[got] == max(counts)


def test_no_map_still_publishes_unmatched_objects(teach, tmp_path, caplog):
    bad = tmp_path / "broken.map"
    bad.write_bytes(b"garbage")
    with caplog.at_level("ERROR"):
        lg = PerceptionLogic(PerceptionConfig(map_path=str(bad)))
    assert "broken.map" in caplog.text and "broken.map" in lg.last_error
    ((_, obj),) = lg.handle(keys.FRAME, frame_at(teach, teach.poses[2]), now=0)
    assert (
        obj.localized_image == -1 and all(m == [] for m in obj.matched_nodes) and obj.instance_ids
    )


def test_goal_with_map_path_switches_map(teach, map_file):
    lg = PerceptionLogic(PerceptionConfig())
    assert lg.topo is None
    assert lg.handle(keys.GOAL, Goal(object_id=12, map_path=map_file), now=0) == []
    ((_, obj),) = lg.handle(keys.FRAME, frame_at(teach, teach.poses[3]), now=0)
    assert obj.localized_image == 3 and any(obj.matched_nodes)


def test_gt_localisation_is_by_position_unless_told(monkeypatch):
    monkeypatch.delenv("IR_PERCEPTION_LOCALIZE", raising=False)
    assert PerceptionConfig().localize == "position"  # the paper's GT-PR
    monkeypatch.setenv("IR_PERCEPTION_LOCALIZE", "pose")
    assert PerceptionConfig().localize == "pose"
