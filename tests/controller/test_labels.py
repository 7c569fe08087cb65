"""Waypoint labels in the robot frame, seed parsing, and one real simulator scene end to end."""

import math

import numpy as np
import pytest

from services.sim.expert import waypoint_labels
from shared.conventions import parse_seeds, training_seeds
from training.data import DataConfig, scene_samples


def test_straight_path_ahead_gives_0p2m_spaced_waypoints():
    path = np.stack([np.linspace(1.0, 4.0, 61), np.full(61, 2.0)], axis=1)  # along +x from (1, 2)
    wp = waypoint_labels(path, np.array([1.0, 2.0, 0.0]))
    np.testing.assert_allclose(wp[:, 0], 0.2 * np.arange(1, 11), atol=1e-5)
    np.testing.assert_allclose(wp[:, 1:], np.tile([0.0, 1.0, 0.0], (10, 1)), atol=1e-5)


def test_robot_facing_away_sees_the_path_behind_it():
    path = np.stack([np.linspace(0.0, 3.0, 61), np.zeros(61)], axis=1)
    wp = waypoint_labels(path, np.array([0.0, 0.0, math.pi]))  # facing -x, path goes +x
    np.testing.assert_allclose(wp[:, 0], -0.2 * np.arange(1, 11), atol=1e-5)
    np.testing.assert_allclose(wp[:, 2], -1.0, atol=1e-5)  # path heading is backwards


def test_left_turn_in_robot_frame():
    path = np.stack([np.zeros(61), np.linspace(0.0, 3.0, 61)], axis=1)  # world +y
    wp = waypoint_labels(path, np.array([0.0, 0.0, 0.0]))  # robot faces +x: path is to its left
    np.testing.assert_allclose(wp[-1, :2], [0.0, 2.0], atol=1e-5)
    np.testing.assert_allclose(wp[-1, 2:], [0.0, 1.0], atol=1e-5)


def test_short_path_repeats_its_end():
    path = np.array([[0.0, 0.0], [0.5, 0.0]])
    wp = waypoint_labels(path, np.array([0.0, 0.0, 0.0]))
    np.testing.assert_allclose(wp[2:, 0], 0.5, atol=1e-5)


def test_parse_seeds_and_refuses_evaluation_seeds():
    assert parse_seeds("0-3,7") == [0, 1, 2, 3, 7]
    with pytest.raises(ValueError, match="evaluation-only"):
        training_seeds("99990-100001")
    with pytest.raises(ValueError, match="end before start"):
        parse_seeds("5-2")


def test_one_real_scene_end_to_end():
    s = scene_samples(0, DataConfig(routes_per_scene=1, states_per_route=12))
    assert len(s) == 12 and s.index.shape == (12, 60, 80) and s.waypoints.shape == (12, 10, 4)
    assert (s.scene_seed == 0).all() and np.isfinite(s.waypoints).all()
    np.testing.assert_allclose(np.linalg.norm(s.waypoints[..., 2:], axis=-1), 1.0, atol=1e-5)
    steps = np.linalg.norm(np.diff(s.waypoints[:, :, :2], axis=1), axis=-1)
    assert np.all(steps <= 0.2 + 1e-4)  # 0.2 m apart along the path (chords are shorter on curves)
    assert s.index.max() >= 1 and s.intent_valid.any()
    np.testing.assert_allclose(np.linalg.norm(s.intent[s.intent_valid], axis=1), 1.0, atol=1e-5)
    # the same seed gives the same data
    again = scene_samples(0, DataConfig(routes_per_scene=1, states_per_route=12))
    np.testing.assert_array_equal(again.waypoints, s.waypoints)
