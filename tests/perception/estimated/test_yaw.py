"""Yaw from the essential matrix (sign, magnitude, degenerate cases) and the bearing fallback."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.perception.estimated.features import extract_rootsift
from services.perception.estimated.synthetic import (
    default_intrinsics,
    make_texture,
    rotate_view,
    two_plane_view,
    two_view_points,
)
from services.perception.estimated.yaw import (
    YawOffsetCalibrator,
    camera_rotation,
    estimate_yaw,
    mask_bearing,
    pixel_bearing,
    predicted_bearing,
    yaw_between,
    yaw_from_rotation,
)

K = default_intrinsics()
YAWS_DEG = [-30, -20, -10, 10, 20, 30]


def test_intrinsics_of_the_simulator_camera():
    fx, fy, cx, cy = K
    assert fx == pytest.approx(160 / math.tan(math.radians(60)))
    assert fy == fx and (cx, cy) == (159.5, 119.5)


def test_turning_left_moves_the_scene_right():
    # A point straight ahead of the map camera: after a left (positive) turn it is seen to
    # the right of the optical axis (camera x > 0), i.e. at a negative robot bearing.
    p = camera_rotation(math.radians(20)) @ np.array([0.0, 0.0, 1.0])
    assert p[0] > 0 and p[1] == 0
    u = K[0] * p[0] / p[2] + K[2]
    assert pixel_bearing(u, K) == pytest.approx(math.radians(-20))
    assert yaw_from_rotation(camera_rotation(0.3)) == pytest.approx(0.3)


@pytest.mark.parametrize("yaw_deg", YAWS_DEG)
def test_points_with_translation(yaw_deg):
    rng = np.random.default_rng(yaw_deg + 100)
    p1, p2 = two_view_points(rng, 300, math.radians(yaw_deg), (0.5, 0.2, 0.0), K)
    est = estimate_yaw(p1, p2, K)
    assert est.accepted and est.method == "essential", est
    assert math.degrees(est.yaw) == pytest.approx(yaw_deg, abs=0.3)
    assert est.inliers >= 0.9 * len(p1)


@pytest.mark.parametrize("yaw_deg", YAWS_DEG)
@pytest.mark.parametrize("centre", [(0.0, 0.0, 0.0), (0.001, 0.0005, 0.0)])
def test_pure_rotation_and_tiny_translation_use_the_homography(yaw_deg, centre):
    # E is degenerate here (recoverPose's cheirality check picks at random); the low-parallax
    # path must take over and still be accurate.
    rng = np.random.default_rng(yaw_deg + 200)
    p1, p2 = two_view_points(rng, 300, math.radians(yaw_deg), centre, K)
    est = estimate_yaw(p1, p2, K)
    assert est.accepted and est.method == "rotation", est
    assert math.degrees(est.yaw) == pytest.approx(yaw_deg, abs=0.3)


def test_too_few_inliers_is_rejected_with_the_reason():
    rng = np.random.default_rng(5)
    p1, p2 = two_view_points(rng, 300, math.radians(15), (0.5, 0.0, 0.0), K)
    est = estimate_yaw(p1[:12], p2[:12], K)
    assert not est.accepted and math.isnan(est.yaw) and est.method == ""
    assert "< 15" in est.reason and est.inliers <= 12
    # The same points pass once the threshold allows them.
    assert estimate_yaw(p1[:12], p2[:12], K, min_inliers=8).accepted


def test_random_correspondences_are_rejected():
    rng = np.random.default_rng(6)
    p1 = rng.uniform([0, 0], [320, 240], size=(200, 2))
    p2 = rng.uniform([0, 0], [320, 240], size=(200, 2))
    assert not estimate_yaw(p1, p2, K).accepted


@pytest.fixture(scope="module")
def texture():
    img = make_texture((240, 320), np.random.default_rng(0))
    return img, extract_rootsift(img)


@pytest.mark.parametrize("yaw_deg", [-20, 10, 30])
def test_textured_pure_rotation(texture, yaw_deg):
    img, feats = texture
    robot = rotate_view(img, math.radians(yaw_deg), K)
    est = yaw_between(feats, extract_rootsift(robot), K)
    assert est.accepted and est.method == "rotation", est
    assert math.degrees(est.yaw) == pytest.approx(yaw_deg, abs=2.0)


def test_textured_two_planes_with_translation():
    # Planes at 3 m and 6 m seen after a planar move: real parallax, so the essential matrix
    # is decomposed (or, when the matches mostly lie on one plane, the planar path). SIFT
    # noise leaves a tail (measured over 160 such pairs: 15 declined, accepted median
    # 0.13 deg, 90% within 0.6 deg, one beyond 2 deg at 3.2 deg), so the check is on the
    # distribution over 12 pairs (measured: all accepted, worst 1.6 deg).
    errors = []
    for seed in range(3):
        img = make_texture((240, 320), np.random.default_rng(seed))
        feats = extract_rootsift(img)
        for yaw_deg, centre in [
            (-30, (0.5, 0.2, 0.0)),
            (-15, (0.3, -0.2, 0.0)),
            (15, (0.2, 0.0, 0.0)),
            (30, (0.0, 0.3, 0.0)),
        ]:
            robot = two_plane_view(img, math.radians(yaw_deg), centre, K)
            est = yaw_between(feats, extract_rootsift(robot), K)
            # Mostly one plane in view: the planar path may answer (or decline) instead.
            assert est.method in ("essential", "plane", ""), est
            errors.append(abs(math.degrees(est.yaw) - yaw_deg) if est.accepted else np.inf)
    errors = np.array(errors)
    ok = errors[np.isfinite(errors)]
    assert ok.size >= 11 and np.median(ok) < 0.5, errors.round(2)
    assert (ok < 2.0).sum() >= ok.size - 1 and ok.max() < 4.0, errors.round(2)


def test_different_textures_are_rejected(texture):
    _img, feats = texture
    other = make_texture((240, 320), np.random.default_rng(1))
    assert not yaw_between(feats, extract_rootsift(other), K).accepted


# --- bearing fallback -------------------------------------------------------------------------


def test_mask_bearing_of_the_centroid_column():
    mask = np.zeros((240, 320), bool)
    assert mask_bearing(mask, K) is None
    mask[100:110, 60:80] = True  # centroid column 69.5: left of centre, positive bearing
    assert mask_bearing(mask, K) == pytest.approx(math.atan2(90.0, K[0]))


def test_predicted_bearing_from_map_geometry():
    assert predicted_bearing((0, 0), 0.0, (1, 1)) == pytest.approx(math.pi / 4)
    assert predicted_bearing((1, 1), math.pi / 2, (0, 1)) == pytest.approx(math.pi / 2)
    # Wraps: a target behind-left seen from a robot facing -x.
    assert predicted_bearing((0, 0), math.pi, (1, -0.1)) == pytest.approx(
        math.atan2(-0.1, 1) - math.pi + 2 * math.pi
    )


def test_calibrator_converges_to_the_yaw_error():
    # The robot believes it faces 0.5 rad but truly faces 0.6: the offset must become +0.1,
    # so that corrected(0.5) == 0.6, through noisy observations and one wrong association.
    rng = np.random.default_rng(2)
    cal = YawOffsetCalibrator(alpha=0.2)
    true_yaw, est_yaw = 0.6, 0.5
    for i in range(60):
        target = rng.uniform(-3, 3, size=2) + [5, 0]
        pred = predicted_bearing((0, 0), est_yaw, target)
        obs = predicted_bearing((0, 0), true_yaw, target) + rng.normal(0, 0.01)
        if i == 30:
            obs += 1.5  # a mis-associated subgoal: gated out
            assert not cal.update(obs, pred)
            continue
        assert cal.update(obs, pred)
    assert cal.offset == pytest.approx(0.1, abs=0.01)
    assert cal.corrected(est_yaw) == pytest.approx(true_yaw, abs=0.01)


def test_calibrator_restarts_after_consistent_rejections():
    cal = YawOffsetCalibrator(alpha=0.5, gate=0.2, max_rejects=3)
    assert cal.update(0.0, 0.05) and cal.offset == pytest.approx(0.05)  # first sample sets it
    assert not cal.update(0.0, 1.0) and not cal.update(0.0, 1.0)
    assert cal.update(0.0, 1.0) and cal.offset == pytest.approx(1.0)  # third in a row: restart
    with pytest.raises(ValueError):
        YawOffsetCalibrator(alpha=0.0)


def test_single_plane_after_translation_is_answered_only_when_unambiguous(texture):
    # One wall at 3 m: the homography fits but is no rotation. Its two decompositions gave
    # (-20.2) alone for a -20 deg turn but (16.3, 9.9) for a 10 deg turn; before the planar
    # check the essential path returned 16.3 here, a 6 deg error.
    img, feats = texture
    flat = (3.0, 3.0)
    one = two_plane_view(img, math.radians(-20), (0.5, 0.3, 0.0), K, depths=flat)
    est = yaw_between(feats, extract_rootsift(one), K)
    assert est.accepted and est.method == "plane", est
    assert math.degrees(est.yaw) == pytest.approx(-20, abs=1.0)
    two = two_plane_view(img, math.radians(10), (0.5, 0.3, 0.0), K, depths=flat)
    est = yaw_between(feats, extract_rootsift(two), K)
    assert not est.accepted and "planar scene" in est.reason, est


def _offset_case(rng, right: float, forward: float, yaw_deg: float, n: int = 200):
    """Points seen by a robot camera standing (right, forward) metres from the map camera, its
    heading turned by yaw: robot pixels with their depth, and the same points' map pixels."""
    from services.perception.estimated.synthetic import default_intrinsics

    k = default_intrinsics()
    fx, fy, cx, cy = k
    x_r = np.stack(
        [rng.uniform(-2, 2, n), rng.uniform(-1, 1, n), rng.uniform(2, 6, n)], axis=1
    )  # in front of the robot camera
    # x_robot = R_y(yaw) (x_map - c): the map camera sees x_map = R^T x_robot + c
    c = np.array([right, 0.9, forward])  # the robot camera is 0.9 m lower (y down)
    x_m = x_r @ camera_rotation(math.radians(yaw_deg)) + c
    keep = x_m[:, 2] > 0.5
    x_r, x_m = x_r[keep], x_m[keep]
    pf = np.stack([fx * x_r[:, 0] / x_r[:, 2] + cx, fy * x_r[:, 1] / x_r[:, 2] + cy], axis=1)
    pm = np.stack([fx * x_m[:, 0] / x_m[:, 2] + cx, fy * x_m[:, 1] / x_m[:, 2] + cy], axis=1)
    inside = (pf[:, 0] >= 0) & (pf[:, 0] < 320) & (pf[:, 1] >= 0) & (pf[:, 1] < 240)
    pf, pm, x_r = pf[inside], pm[inside], x_r[inside]
    pf = np.round(pf)  # depth is read at whole pixels
    depth = np.zeros((240, 320), np.float32)
    depth[pf[:, 1].astype(int), pf[:, 0].astype(int)] = x_r[:, 2]
    return pm, pf, depth, k


@pytest.mark.parametrize(
    ("right", "forward", "yaw_deg"), [(0.5, 0.3, 0.0), (-0.4, -0.6, 20.0), (0.0, 1.2, -30.0)]
)
def test_relative_position_finds_the_robot_camera_in_the_map_camera_frame(right, forward, yaw_deg):
    from services.perception.estimated.yaw import offset_position, relative_position

    rng = np.random.default_rng(7)
    pm, pf, depth, k = _offset_case(rng, right, forward, yaw_deg)
    off = relative_position(pm, pf, depth, k, k)
    assert off.accepted, off
    assert off.right == pytest.approx(right, abs=0.05)
    assert off.forward == pytest.approx(forward, abs=0.05)
    # a map camera at (2, 1) facing +y: ahead is +y, its right is +x
    x, y = offset_position((2.0, 1.0, math.pi / 2), off)
    assert (x, y) == (pytest.approx(2.0 + right, abs=0.05), pytest.approx(1.0 + forward, abs=0.05))


def test_relative_position_rejects_without_depth_or_beyond_its_range():
    from services.perception.estimated.yaw import relative_position

    rng = np.random.default_rng(8)
    pm, pf, depth, k = _offset_case(rng, 0.2, 0.2, 0.0)
    off = relative_position(pm, pf, np.zeros_like(depth), k, k)
    assert not off.accepted and "with depth" in off.reason
    far = relative_position(*_offset_case(rng, 0.0, 3.5, 0.0)[:3], k, k)
    assert not far.accepted and "offset 3.5 m" in far.reason
    shuffled = relative_position(pm, rng.permutation(pf), depth, k, k)
    assert not shuffled.accepted


def test_relative_position_leaves_out_a_ceiling_of_wrong_matches():
    from services.perception.estimated.yaw import relative_position

    rng = np.random.default_rng(9)
    pm, pf, depth, k = _offset_case(rng, 0.3, 0.4, 10.0, n=120)
    fx, fy, cx, cy = k
    # 150 matches on a ceiling 2.5 m above the floor (the robot camera at 0.4 m): their map
    # pixels shifted by 25 px, as a repeating texture matched one tile off
    n = 150
    z = rng.uniform(2.0, 4.0, n)
    y = -(2.5 - 0.4) * np.ones(n)
    x = rng.uniform(-1.5, 1.5, n)
    u, v = np.round(fx * x / z + cx), np.round(fy * y / z + cy)
    inside = (u >= 0) & (u < 320) & (v >= 0) & (v < 240)
    u, v, z = u[inside], v[inside], z[inside]
    depth[v.astype(int), u.astype(int)] = z
    pf_all = np.concatenate([pf, np.stack([u, v], 1)])
    pm_all = np.concatenate([pm, np.stack([u + 25.0, v + 5.0], 1)])
    kept = relative_position(pm_all, pf_all, depth, k, k, camera_height=0.4)
    assert kept.accepted and kept.right == pytest.approx(0.3, abs=0.05), kept
    assert kept.forward == pytest.approx(0.4, abs=0.05)
    # without the height band the ceiling outvotes the objects
    loose = relative_position(pm_all, pf_all, depth, k, k, drop=0.9)
    assert not loose.accepted or abs(loose.forward - 0.4) > 0.1, loose
