"""RoboHop and TANGO baselines on hand-built guidance and analytic depth."""

from __future__ import annotations

import math

import numpy as np

from services.controller.baselines import path_waypoints, ray_waypoints
from services.controller.baselines.robohop import robohop_steer
from services.controller.baselines.tango import Tango
from services.safety.control_law import Limits, control_law
from services.safety.synthetic import Box, default_intrinsics, render_depth
from shared.messages import CameraFrame, Guidance

OUT = 1e6


def guidance(masks: dict[int, tuple[slice, slice]], dist: dict[int, float]) -> Guidance:
    inst = np.zeros((60, 80), np.int32)
    for i, (rs, cs) in masks.items():
        inst[rs, cs] = i
    ids = list(masks)
    return Guidance(instances=inst, instance_ids=ids, distances=[dist[i] for i in ids], outlier=OUT)


def test_robohop_golden_weights():
    # centroids at u = 9.5 (left) and u = 69.5 (right); the right one is nearer the goal
    g = guidance(
        {10: (slice(20, 30), slice(5, 15)), 11: (slice(20, 30), slice(65, 75))}, {10: 4.0, 11: 1.0}
    )
    omega, spin = robohop_steer(g)
    w_right = math.exp(5) / (math.exp(5) + 1)  # minmax: right 0 -> logit 5, left 1 -> 0
    x_off = w_right * (69.5 - 40) + (1 - w_right) * (9.5 - 40)
    assert not spin
    assert abs(omega - (-x_off / 40)) < 1e-12
    assert omega < 0  # turn right, toward the low-distance instance


def test_robohop_ignores_outliers_and_turns_in_place():
    g = guidance(
        {10: (slice(0, 5), slice(0, 5)), 11: (slice(0, 5), slice(70, 80))}, {10: OUT, 11: 2.0}
    )
    omega, spin = robohop_steer(g)
    assert spin and omega < 0  # the lone valid instance is on the right
    wp = ray_waypoints(omega, turn_in_place=True)
    v, w = control_law(tuple(wp[-1, :2]), limits=Limits(smoothing=1.0))
    assert v == 0.0 and w == -Limits().w_max


def test_path_waypoints_spacing_and_heading():
    wp = path_waypoints(np.array([[1.0, 0.0], [1.0, 3.0]]))
    steps = np.linalg.norm(np.diff(np.vstack([[0, 0], wp[:, :2]]), axis=0), axis=1)
    np.testing.assert_allclose(steps, 0.2, atol=1e-6)
    np.testing.assert_allclose(np.hypot(wp[:, 2], wp[:, 3]), 1.0, atol=1e-6)
    assert wp[-1, 0] == np.float32(1.0) and wp[-1, 3] > 0.99  # turned left onto the 2nd leg


def _frame(boxes):
    intr = default_intrinsics()
    depth = render_depth(boxes, 320, 240, intr, 0.4)
    return CameraFrame(
        depth=depth.astype(np.float32),
        instances=np.zeros((240, 320), np.int32),
        intrinsics=intr,
        camera_height=0.4,
    )


def test_tango_plans_around_a_wall_to_the_subgoal():
    # a wall straight ahead at 1.5 m covering the centre; the target instance is on the left
    frame = _frame([Box(1.5, 1.7, -1.0, 0.4, 1.0)])
    g = guidance({12: (slice(20, 40), slice(0, 20))}, {12: 1.0})
    r = Tango().plan(g, frame)
    assert not r.fallback and r.goal_xy[1] > 0
    assert np.all(r.waypoints[:, 1] >= -0.05)  # the path goes left, around the wall
    # no waypoint inside the wall
    assert not np.any(
        (r.waypoints[:, 0] > 1.3)
        & (r.waypoints[:, 0] < 1.9)
        & (r.waypoints[:, 1] < 0.6)
        & (r.waypoints[:, 1] > -1.2)
    )


def test_tango_falls_back_to_robohop_without_valid_instances():
    frame = _frame([])
    g = guidance({12: (slice(20, 40), slice(0, 20))}, {12: OUT})
    assert Tango().plan(g, frame).fallback
