"""Estimated perception of robot-height frames against an estimated map of the teach run,
with no truth read at run time: the localised image is near the robot, masks associated to
map nodes are the right objects (scored against the simulator's ids afterwards), accepted
yaws are close, and the logic turns a frame without ids or pose into the usual objects."""

from __future__ import annotations

import math

import numpy as np
import pytest

from evaluation.estimated_map import build_estimated_map, goal_in_estimated_map, object_ids
from services.perception.config import PerceptionConfig
from services.perception.estimated.mapfeatures import (
    features_path,
    image_features,
    load_map_features,
    save_map_features,
)
from services.perception.estimated.pipeline import EstimatedPerception, match_scores
from services.perception.estimated.segmentation import Segmenter
from services.perception.estimated.vlad import load_vocabulary
from services.perception.estimated_logic import EstimatedPerceptionLogic
from services.perception.logic import PerceptionLogic
from services.sim.episodes import make_episodes
from services.sim.geodesic import Geodesic
from services.sim.scene import generate_scene
from services.sim.traversal import frame_poses, render_traversal
from services.sim.world import Simulator
from shared import keys
from shared.geometry import wrap_angle
from shared.mapfile import save_map
from shared.messages import CameraFrame, Goal, Odometry, PerceptionObjects, VelocityCommand
from shared.odometry import arc, compose
from shared.service import Reject
from shared.topomap import MapError

SEED = 900  # a validation scene (version 2, textured)
OFFSET = np.array([0.2, -0.1, 0.3])  # the robot off the teach poses: 0.22 m and 17 deg


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    cfg = PerceptionConfig()
    seg = Segmenter(cfg.segmenter)
    scene = generate_scene(SEED, 2)
    sim = Simulator(scene)
    try:
        ep = make_episodes(SEED, "imitate", 1, geodesic=Geodesic(scene))[0]
        trav = render_traversal(sim, ep.teach_route, look_at=ep.goal_xy, look_object=ep.goal_object)
        poses = frame_poses(ep.teach_route)[::2] + OFFSET
        frames = [(p, sim.render(pose=p, camera_height=0.4)) for p in poses]
        back = [(p[0], p[1], wrap_angle(p[2] + math.pi)) for p in poses]  # turned round
        reversed_frames = [sim.render(pose=p, camera_height=0.4) for p in back]
    finally:
        sim.close()
    topo, _ = build_estimated_map(trav, seg)
    feats = image_features(trav.rgb)
    path = save_map(topo, tmp_path_factory.mktemp("map") / "est.irmap")
    save_map_features(feats, path)
    return {
        "cfg": cfg,
        "seg": seg,
        "trav": trav,
        "ep": ep,
        "topo": topo,
        "feats": feats,
        "frames": frames,
        "reversed": reversed_frames,
        "path": path,
        "scene": scene,
    }


def test_map_features_round_trip_and_name_the_fix(world, tmp_path):
    back = load_map_features(world["path"], world["topo"].num_images)
    assert len(back) == world["topo"].num_images
    for a, b in zip(world["feats"], back, strict=True):
        assert np.array_equal(a.keypoints, b.keypoints)
        assert np.allclose(a.descriptors, b.descriptors, atol=1e-3)
    with pytest.raises(MapError, match="features of .* for a map of 3 images"):
        load_map_features(world["path"], 3)
    with pytest.raises(MapError, match="--perception estimated"):
        load_map_features(tmp_path / "none.irmap", 1)
    assert features_path("a/b.irmap").name == "b.irmap.features.npz"


def test_objects_are_the_zero_weight_components(world):
    topo = world["topo"]
    zero = topo.edge_weight == 0
    assert zero.sum() > 0
    ids = object_ids(topo)
    assert np.array_equal(ids, topo.node_instance)
    assert np.all(ids[topo.edge_src[zero]] == ids[topo.edge_dst[zero]])
    assert ids.min() == 1 and len(np.unique(ids)) < topo.num_nodes  # some nodes were joined
    goal = goal_in_estimated_map(topo, world["trav"].instances, world["ep"].goal_object)
    nodes = topo.nodes_of_object(goal)
    assert nodes.size >= 1
    gt = world["trav"].instances
    hit = [(gt[topo.node_image[n]][topo.mask(n)] == world["ep"].goal_object).mean() for n in nodes]
    assert max(hit) > 0.5, hit  # the goal's estimated object is mostly the true goal
    assert goal_in_estimated_map(topo, gt, 10**6) == -1


@pytest.mark.parametrize("place", ["gt", "vlad"])
def test_frames_are_localised_associated_and_turned(world, place):
    vocab = load_vocabulary(world["cfg"].vocabulary) if place == "vlad" else None
    p = EstimatedPerception(world["topo"], world["feats"], world["seg"], vocab)
    topo, trav, scene = world["topo"], world["trav"], world["scene"]
    structure = list(scene.structure_ids)
    near, right, wrong, yaw_err = [], 0, 0, []
    for pose, obs in world["frames"]:
        p.reset()  # independent frames: no yaw carried from one to the next
        est = p(obs.rgb, obs.depth, 0.4, obs.intrinsics, truth_pose=pose if place == "gt" else None)
        assert est.labels.shape == obs.depth.shape and len(est.matched) == len(est.ids)
        near.append(math.hypot(est.pose[0] - pose[0], est.pose[1] - pose[1]) <= 2.0)
        _n, r, w = match_scores(est, obs.instances, topo, trav.instances, structure)
        right, wrong = right + r, wrong + w
        if est.yaw_from != "fallback":
            d = (est.pose[2] - pose[2] + math.pi) % (2 * math.pi) - math.pi
            yaw_err.append(abs(math.degrees(d)))
    # measured on this scene: 11 of 11 within 2 m (both localisers); 16 masks associated, 14
    # right (GT-PR) and 13 (VLAD-PR); 4-5 accepted yaws, within 1 deg but one of 11 deg
    assert np.mean(near) >= 0.8, near
    assert right >= 8 and right / (right + wrong) >= 0.7, (right, wrong)
    assert len(yaw_err) >= 2 and np.median(yaw_err) <= 3.0, yaw_err
    assert sum(p.counts.values()) == len(world["frames"])


def _no_truth_frame(obs, seq: int = 0) -> CameraFrame:
    return CameraFrame(
        seq=seq, stamp=0.25 * seq, rgb=obs.rgb, depth=obs.depth, intrinsics=obs.intrinsics
    )


def test_the_logic_publishes_objects_from_a_frame_without_truth(world):
    logic = EstimatedPerceptionLogic(
        PerceptionConfig(mode="estimated", map_path=str(world["path"]), max_age_s=0)
    )
    ((key, out),) = logic.handle(keys.FRAME, _no_truth_frame(world["frames"][3][1]), 0.0)
    assert key == keys.OBJECTS and isinstance(out, PerceptionObjects)
    assert out.localized_image >= 0 and out.instances.shape == (60, 80)
    assert out.pose[:2] == tuple(world["topo"].image_poses[out.localized_image, :2])
    assert set(out.instance_ids) <= set(np.unique(out.instances).tolist())
    assert logic.stats_extra()["stage_ms"]["segment"] > 0


def test_without_the_feature_file_it_says_so_and_matches_nothing(world, tmp_path):
    bare = save_map(world["topo"], tmp_path / "bare.irmap")
    logic = EstimatedPerceptionLogic(PerceptionConfig(mode="estimated", max_age_s=0))
    logic.handle(keys.GOAL, Goal(object_id=1, map_path=str(bare)), 0.0)
    assert "--perception estimated" in logic.stats_extra()["error"]
    ((_, out),) = logic.handle(keys.FRAME, _no_truth_frame(world["frames"][0][1]), 0.0)
    assert out.localized_image == -1 and all(m == [] for m in out.matched_nodes)
    assert out.instance_ids  # the masks are still there, for the controller and the viewer


def test_gt_perception_refuses_a_frame_without_truth(world):
    logic = PerceptionLogic(PerceptionConfig(max_age_s=0))
    with pytest.raises(Reject, match="IR_PERCEPTION_MODE=estimated") as e:
        logic.handle(keys.FRAME, _no_truth_frame(world["frames"][0][1]), 0.0)
    assert e.value.reason == "no_truth"


def test_between_estimates_the_yaw_is_carried_by_odometry(world):
    """A rejected essential matrix: the last yaw turned by what was commanded since, not the
    map image's yaw; before any estimate, the paper's fallback (the image's yaw)."""
    vocab = load_vocabulary(world["cfg"].vocabulary)
    p = EstimatedPerception(world["topo"], world["feats"], world["seg"], vocab)
    for _pose, obs in world["frames"]:  # the first frame whose yaw the essential matrix gives
        p.reset()
        first = p(obs.rgb, obs.depth, 0.4, obs.intrinsics)
        if first.yaw_from not in ("fallback", "odometry"):
            break
    assert first.yaw_from not in ("fallback", "odometry")
    black = np.zeros_like(obs.rgb)  # no keypoints: nothing to estimate the yaw from
    nxt = p(black, obs.depth, 0.4, obs.intrinsics, turned=0.25)
    assert nxt.yaw_from == "odometry"
    assert nxt.pose[2] == pytest.approx(first.pose[2] + 0.25)
    p.reset()
    fresh = p(black, obs.depth, 0.4, obs.intrinsics)
    assert fresh.yaw_from == "fallback"
    assert fresh.pose[2] == pytest.approx(world["topo"].image_poses[fresh.localized, 2])


def test_calibrated_tracking_learns_from_the_yaw_fixes_how_the_base_turns(world):
    """track="calibrated": the same view fixed again after a commanded turn measures a base
    that did not turn, so the next turn carried without a fix is smaller than commanded;
    track="odometry" carries the commands as they are."""
    vocab = load_vocabulary(world["cfg"].vocabulary)
    for _pose, obs in world["frames"]:
        probe = EstimatedPerception(world["topo"], world["feats"], world["seg"], vocab)
        if probe(obs.rgb, obs.depth, 0.4, obs.intrinsics).yaw_from not in ("fallback", "odometry"):
            break
    black = np.zeros_like(obs.rgb)
    carried = {}
    for track in ("odometry", "calibrated"):
        p = EstimatedPerception(world["topo"], world["feats"], world["seg"], vocab, track=track)
        first = p(obs.rgb, obs.depth, 0.4, obs.intrinsics)
        for _ in range(4):  # commanded to turn, seen not to
            fixed = p(obs.rgb, obs.depth, 0.4, obs.intrinsics, turned=0.1, moved=0.0)
            assert fixed.yaw_from not in ("fallback", "odometry")
            assert fixed.pose[2] == pytest.approx(first.pose[2], abs=1e-6)
        nxt = p(black, obs.depth, 0.4, obs.intrinsics, turned=0.2)
        assert nxt.yaw_from == "odometry"
        carried[track] = wrap_angle(nxt.pose[2] - first.pose[2])
    assert carried["odometry"] == pytest.approx(0.2)
    assert p.odometry.stretches == 4 and p.odometry.gain < -0.3  # ridge-shrunk from -1
    assert carried["calibrated"] == pytest.approx(0.2 * (1.0 + p.odometry.gain))
    assert carried["calibrated"] < 0.15


def test_the_logic_turns_the_yaw_by_the_commanded_rate_within_an_episode(world):
    logic = EstimatedPerceptionLogic(
        PerceptionConfig(mode="estimated", map_path=str(world["path"]), max_age_s=0)
    )
    for _pose, obs in world["frames"]:
        logic.pipeline.reset()
        logic._last = None
        ((_, first),) = logic.handle(keys.FRAME, _no_truth_frame(obs, 0), 0.0)
        if logic.stats_extra()["yaw_from"].get("fallback", 0) == 0 and first.localized_image >= 0:
            break
        logic.pipeline.counts.clear()
    logic.handle(keys.CMD, VelocityCommand(v=0.4, w=0.5), 0.0)
    black = CameraFrame(
        seq=2, stamp=0.5, rgb=np.zeros_like(obs.rgb), depth=obs.depth, intrinsics=obs.intrinsics
    )
    ((_, nxt),) = logic.handle(keys.FRAME, black, 0.5)  # 0.5 s after the first frame
    assert nxt.pose[2] == pytest.approx(first.pose[2] + 0.5 * 0.5)
    # and, VLAD-PR's default, the position by the commanded speed: 0.2 m half way round
    heading = first.pose[2] + 0.5 * 0.5 / 2
    assert nxt.pose[:2] == pytest.approx(
        (first.pose[0] + 0.2 * math.cos(heading), first.pose[1] + 0.2 * math.sin(heading))
    )
    assert logic.stats_extra()["place_from"].get("odometry") == 1
    assert logic.stats_extra()["odometry"] == {}  # no calibration unless track="calibrated"
    assert set(logic.stats_extra()["matched_by"]) == {"features", "reprojected"}
    held = {"held": 0, "confirmed": 0}  # the fix gate (on by default): nothing jumped
    assert logic.stats_extra()["fixes_held"] == {"position": held, "yaw": held}
    black.episode_id = "another"
    logic.handle(keys.FRAME, black, 0.6)
    assert logic.stats_extra()["yaw_from"].get("fallback", 0) == 1  # nothing carried over


def test_the_logic_carries_the_pose_by_the_bases_odometry_where_it_comes(world):
    """A base that publishes its odometry (base/odom): the yaw and position between fixes
    follow what it measured (0.3 rad and 0.25 m here), not the commands (0.5 rad/s and
    0.4 m/s for 0.5 s); with IR_PERCEPTION_BASE_ODOMETRY=false, the commands again."""
    measured = arc((0.0, 0.0, 0.0), 0.5, 0.6, 0.5)
    moved = {}
    for use in (True, False):
        cfg = PerceptionConfig(
            mode="estimated", map_path=str(world["path"]), max_age_s=0, base_odometry=use
        )
        logic = EstimatedPerceptionLogic(cfg)
        for _pose, obs in world["frames"]:
            logic.pipeline.reset()
            logic._last = None
            logic.handle(keys.ODOM, Odometry(stamp=0.0, pose=(1.0, 2.0, 0.0)), 0.0)
            ((_, first),) = logic.handle(keys.FRAME, _no_truth_frame(obs, 0), 0.0)
            if (
                logic.stats_extra()["yaw_from"].get("fallback", 0) == 0
                and first.localized_image >= 0
            ):
                break
            logic.pipeline.counts.clear()
        logic.handle(keys.CMD, VelocityCommand(v=0.4, w=0.5), 0.0)
        logic.handle(keys.ODOM, Odometry(stamp=0.5, pose=compose((1.0, 2.0, 0.0), measured)), 0.0)
        black = CameraFrame(
            seq=2, stamp=0.5, rgb=np.zeros_like(obs.rgb), depth=obs.depth, intrinsics=obs.intrinsics
        )
        ((_, nxt),) = logic.handle(keys.FRAME, black, 0.5)
        turned = wrap_angle(nxt.pose[2] - first.pose[2])
        moved[use] = (turned, math.hypot(nxt.pose[0] - first.pose[0], nxt.pose[1] - first.pose[1]))
        assert logic.stats_extra()["motion_from"] == ({"odometry": 1} if use else {"commands": 1})
    assert moved[True] == pytest.approx((0.3, math.hypot(*measured[:2])))
    assert moved[False] == pytest.approx((0.25, 0.2))


def test_the_logic_reports_what_the_calibration_measured_of_the_base(world):
    """track="calibrated": a view fixed again 0.5 s after a commanded turn shows a base that
    did not turn; the stats say so (a negative turn gain) and count the stretch."""
    cfg = PerceptionConfig(
        mode="estimated", map_path=str(world["path"]), max_age_s=0, track="calibrated"
    )
    logic = EstimatedPerceptionLogic(cfg)
    for _pose, obs in world["frames"]:
        logic.pipeline.reset()
        logic.pipeline.counts.clear()
        logic._last = None
        logic.handle(keys.FRAME, _no_truth_frame(obs, 0), 0.0)
        if logic.pipeline.counts.get("fallback", 0) == 0:
            break
    logic.handle(keys.CMD, VelocityCommand(v=0.0, w=0.5), 0.0)
    again = _no_truth_frame(obs, 0)
    again.seq, again.stamp = 2, 0.5
    logic.handle(keys.FRAME, again, 0.5)
    odo = logic.stats_extra()["odometry"]
    assert odo["stretches"] == 1 and odo["rejected"] == 0
    assert -0.5 <= odo["turn_gain"] < -0.3 and odo["curvature_rad_per_m"] == 0.0
    assert logic.pipeline.odometry.turn(0.1, 0.0) == pytest.approx(0.1 * (1 + odo["turn_gain"]))


def test_the_heading_is_unknown_until_a_yaw_is_measured_or_the_search_ends(world):
    """With a heading search, frames whose yaw is only the map image's (no keypoints to
    measure it from) say heading_known=False until heading_search_s has passed; a measured
    yaw makes it known for the rest of the episode; without a search it is always known."""
    obs = world["frames"][0][1]
    black = np.zeros_like(obs.rgb)

    def frame(rgb, seq, episode="e1"):
        return CameraFrame(
            seq=seq,
            stamp=0.5 * seq,
            rgb=rgb,
            depth=obs.depth,
            intrinsics=obs.intrinsics,
            episode_id=episode,
        )

    cfg = dict(mode="estimated", map_path=str(world["path"]), max_age_s=0)
    logic = EstimatedPerceptionLogic(PerceptionConfig(**cfg, heading_search_s=2.0))
    known = [logic.handle(keys.FRAME, frame(black, i), 0.0)[0][1].heading_known for i in range(6)]
    assert known == [False, False, False, False, True, True]  # stamps 0 .. 2.5 s
    off = EstimatedPerceptionLogic(PerceptionConfig(**cfg))
    assert off.handle(keys.FRAME, frame(black, 0), 0.0)[0][1].heading_known
    for _pose, seen in world["frames"]:  # a frame whose yaw the essential matrix measures
        logic.handle(keys.FRAME, frame(seen.rgb, 0, "e2"), 0.0)
        if logic._measured:
            break
    assert logic._measured
    out = logic.handle(keys.FRAME, frame(black, 1, "e2"), 0.0)[0][1]
    assert out.heading_known  # measured once this episode: known from then on
    out = logic.handle(keys.FRAME, frame(black, 0, "e3"), 0.0)[0][1]
    assert not out.heading_known  # a new episode searches again


def test_pnp_position_moves_the_robot_off_its_map_image_where_it_is_measured(world):
    """position="pnp": the robot's offset from its localised image (PnP of the matches with the
    frame's depth) where accepted, else the image's own position, never a wild answer."""
    topo = world["topo"]
    with pytest.raises(ValueError, match="position='gps'"):
        EstimatedPerception(topo, world["feats"], world["seg"], None, position="gps")
    p = EstimatedPerception(topo, world["feats"], world["seg"], None, position="pnp")
    image_err, pnp_err = [], []
    for pose, obs in world["frames"]:
        p.reset()
        before = dict(p.position_counts)
        est = p(obs.rgb, obs.depth, 0.4, obs.intrinsics, truth_pose=pose)
        err = math.hypot(est.pose[0] - pose[0], est.pose[1] - pose[1])
        accepted = p.position_counts.get("pnp", 0) > before.get("pnp", 0)
        (pnp_err if accepted else image_err).append(err)
    # measured on this scene's frames (0.22 m off the teach poses): the accepted offsets put the
    # robot within a few cm; the others keep the image's position
    assert pnp_err and max(pnp_err) < 0.15, pnp_err
    assert all(abs(e - math.hypot(*OFFSET[:2])) < 0.25 for e in image_err), image_err
    assert sum(p.position_counts.values()) == len(world["frames"])
    assert sum(p.counts.values()) == len(world["frames"])


def test_with_odometry_tracking_the_position_is_carried_from_one_pnp_fix_to_the_next(world):
    """track="odometry": a frame PnP places is put there (near the truth, not at its map
    image); a frame with nothing to verify (black: no keypoints) where the fix moved by the
    odometry says, localised to the map image nearest that; without tracking it takes the
    search's unverified pick and that image's position."""
    vocab = load_vocabulary(world["cfg"].vocabulary)
    topo = world["topo"]
    tracked = EstimatedPerception(topo, world["feats"], world["seg"], vocab, track="odometry")
    for pose, obs in world["frames"]:  # noqa: B007 (a frame PnP places, with a measured yaw)
        tracked.reset()
        tracked.position_counts.clear()
        first = tracked(obs.rgb, obs.depth, 0.4, obs.intrinsics)
        if tracked.position_counts.get("pnp") and first.yaw_from not in ("fallback", "odometry"):
            break
    assert tracked.position_counts.get("pnp") == 1
    assert math.dist(first.pose[:2], pose[:2]) < 0.1  # the image's own is 0.22 m off
    assert tracked.place_counts == {}  # nothing carried yet: the first frame is the search's
    x, y, yaw = first.pose
    black = np.zeros_like(obs.rgb)
    nxt = tracked(black, obs.depth, 0.4, obs.intrinsics, turned=0.0, moved=1.0)
    assert nxt.pose[:2] == pytest.approx((x + math.cos(yaw), y + math.sin(yaw)))
    dist = np.hypot(topo.image_poses[:, 0] - nxt.pose[0], topo.image_poses[:, 1] - nxt.pose[1])
    assert nxt.localized == int(np.argmin(dist))
    assert tracked.place_counts == {"odometry": 1}
    again = tracked(obs.rgb, obs.depth, 0.4, obs.intrinsics)  # verified and placed again
    assert again.localized == first.localized and again.pose[:2] == pytest.approx((x, y))
    assert tracked.place_counts == {"odometry": 1, "place": 1}
    plain = EstimatedPerception(topo, world["feats"], world["seg"], vocab)
    plain(obs.rgb, obs.depth, 0.4, obs.intrinsics)
    blind = plain(black, obs.depth, 0.4, obs.intrinsics, moved=1.0)
    assert blind.pose[:2] == pytest.approx(tuple(topo.image_poses[blind.localized, :2]))
    truth = tracked(black, obs.depth, 0.4, obs.intrinsics, truth_pose=pose, moved=1.0)
    assert truth.pose[:2] == pytest.approx(tuple(topo.image_poses[truth.localized, :2]))  # GT-PR
    with pytest.raises(ValueError, match="track='gps'"):
        EstimatedPerception(topo, world["feats"], world["seg"], vocab, track="gps")


def test_reprojection_matches_a_robot_turned_back_by_where_the_map_put_things(world):
    """reproject (with tracking): after a PnP fix, the same place seen turned round matches
    almost nothing by its features, but the map's node points projected from the tracked pose
    land in its masks, and most of those matches are the right objects. Nothing is projected
    before the episode's first fix, without `reproject`, or with GT-PR (the paper's)."""
    vocab = load_vocabulary(world["cfg"].vocabulary)
    topo, trav, scene = world["topo"], world["trav"], world["scene"]
    structure = set(scene.structure_ids)

    def tracked(**kw):
        return EstimatedPerception(
            topo, world["feats"], world["seg"], vocab, track="odometry", **kw
        )

    right = wrong = projected = 0
    for i, (_pose, obs) in enumerate(world["frames"]):
        p = tracked(reproject=True)
        p(obs.rgb, obs.depth, 0.4, obs.intrinsics)
        if not p.position_counts.get("pnp"):  # no fix: nothing to project from
            continue
        back = world["reversed"][i]
        est = p(back.rgb, back.depth, 0.4, back.intrinsics, turned=math.pi)
        projected += est.reprojected
        assert p.match_counts["reprojected"] == est.reprojected  # what the stats report
        _n, r, w = match_scores(est, back.instances, topo, trav.instances, structure)
        right, wrong = right + r, wrong + w
        # the same frames without reprojection, and before any fix: nothing projected
        q = tracked()
        q(obs.rgb, obs.depth, 0.4, obs.intrinsics)
        assert q(back.rgb, back.depth, 0.4, back.intrinsics, turned=math.pi).reprojected == 0
        assert tracked(reproject=True)(back.rgb, back.depth, 0.4, back.intrinsics).reprojected == 0
    # measured: 40 masks projected, of the scored ones 8 right and 3 wrong
    assert projected >= 30, projected
    assert right >= 6 and right >= 2 * wrong, (right, wrong)
    _pose, obs = world["frames"][0]
    gt = tracked(reproject=True)
    for _ in range(2):
        assert gt(obs.rgb, obs.depth, 0.4, obs.intrinsics, truth_pose=_pose).reprojected == 0


def test_a_fix_that_jumps_from_the_tracked_pose_waits_until_three_agree(world):
    """gate (with tracking): after a PnP fix, a frame from a place metres away that the
    odometry says the robot never drove to is held (the tracked position stands) and taken on
    the third such frame; a view the odometry says has turned 34 deg keeps the carried yaw
    until three yaw fixes agree. Without the gate each is taken at once."""
    vocab = load_vocabulary(world["cfg"].vocabulary)
    topo = world["topo"]

    def tracked(gate):
        return EstimatedPerception(
            topo, world["feats"], world["seg"], vocab, track="odometry", gate=gate
        )

    fixed = []  # frames PnP places, with a measured yaw
    for pose, obs in world["frames"]:
        p = tracked(True)
        est = p(obs.rgb, obs.depth, 0.4, obs.intrinsics)
        if p.position_counts.get("pnp") and est.yaw_from not in ("fallback", "odometry"):
            fixed.append((pose, obs, est))
    a = fixed[0]
    b = next(f for f in fixed if math.dist(f[0][:2], a[0][:2]) > 1.0)
    for gate in (True, False):
        p = tracked(gate)
        start = p(a[1].rgb, a[1].depth, 0.4, a[1].intrinsics).pose
        seen = [p(b[1].rgb, b[1].depth, 0.4, b[1].intrinsics).pose for _ in range(3)]
        moved = [math.dist(s[:2], start[:2]) for s in seen]
        if gate:
            assert moved[:2] == [0.0, 0.0], moved
            assert math.dist(seen[2][:2], b[2].pose[:2]) < 0.05
            assert p.position_counts == {"pnp": 2, "held": 2}
        else:
            assert all(math.dist(s[:2], b[2].pose[:2]) < 0.05 for s in seen), seen
    turn = 0.6
    for gate in (True, False):
        p = tracked(gate)
        yaw0 = p(a[1].rgb, a[1].depth, 0.4, a[1].intrinsics).pose[2]
        first = p(a[1].rgb, a[1].depth, 0.4, a[1].intrinsics, turned=turn)
        later = [p(a[1].rgb, a[1].depth, 0.4, a[1].intrinsics) for _ in range(2)]
        if gate:  # held twice: the commanded turn stands, then the view's yaw is taken
            assert [e.yaw_from for e in (first, later[0])] == ["odometry", "odometry"]
            assert first.pose[2] == pytest.approx(wrap_angle(yaw0 + turn))
            assert later[1].yaw_from not in ("odometry", "fallback")
            assert abs(wrap_angle(later[1].pose[2] - yaw0)) < math.radians(3)
            assert (p.yaw_gate.held, p.yaw_gate.confirmed) == (2, 1)
        else:
            assert abs(wrap_angle(first.pose[2] - yaw0)) < math.radians(3)
