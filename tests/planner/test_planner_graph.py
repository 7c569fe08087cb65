"""Dijkstra to the goal and the 2-hop node on hand-built graphs, against brute force."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

from shared.topomap import MapError
from shared.topoplan import NO_NODE, adjacency, plan_on


def random_graph(rng: np.random.Generator, n: int, e: int, zero_frac: float):
    src = rng.integers(0, n, e)
    dst = rng.integers(0, n, e)
    w = rng.uniform(0.1, 3.0, e)
    w[rng.random(e) < zero_frac] = 0.0
    return src.astype(np.int32), dst.astype(np.int32), w


def brute_force(n, src, dst, w, goals):
    """All-pairs Floyd–Warshall over a dense matrix with inf for 'no edge'."""
    dense = np.full((n, n), np.inf)
    np.fill_diagonal(dense, 0.0)
    for a, b, c in zip(src, dst, w, strict=True):
        if a != b:
            dense[a, b] = dense[b, a] = min(dense[a, b], c)
    # Hand-written Floyd–Warshall: scipy's dense input would read the zero edges as "no edge".
    for k in range(n):
        dense = np.minimum(dense, dense[:, k, None] + dense[None, k, :])
    return dense[:, goals].min(axis=1)


@pytest.mark.parametrize("seed", range(5))
def test_distances_equal_floyd_warshall_and_networkx(seed):
    rng = np.random.default_rng(seed)
    n = 40
    src, dst, w = random_graph(rng, n, 70, zero_frac=0.3)
    goals = np.array([3, 17])
    plan = plan_on(adjacency(n, src, dst, w), goals)
    np.testing.assert_allclose(plan.distance, brute_force(n, src, dst, w, goals))
    g = nx.Graph()
    g.add_nodes_from(range(n))
    for a, b, c in zip(src.tolist(), dst.tolist(), w.tolist(), strict=True):
        if a != b and (not g.has_edge(a, b) or g[a][b]["weight"] > c):
            g.add_edge(a, b, weight=c)
    ref = nx.multi_source_dijkstra_path_length(g, set(goals.tolist()))
    for node in range(n):
        assert plan.distance[node] == pytest.approx(ref.get(node, math.inf))
    # Every path really has length d and ends at a goal node.
    for node in range(n):
        path = plan.path(node)
        if not path:
            assert not np.isfinite(plan.distance[node])
            continue
        assert path[-1] in goals.tolist()
        length = sum(g[a][b]["weight"] for a, b in zip(path[:-1], path[1:], strict=True))
        assert length == pytest.approx(plan.distance[node])


def test_zero_weight_edges_survive_and_two_images_of_one_object_have_equal_d():
    # Object A seen in images 0,1,2 -> nodes 0,1,2 joined by weight 0; goal object at node 4.
    src = np.array([0, 1, 2, 3])
    dst = np.array([1, 2, 3, 4])
    w = np.array([0.0, 0.0, 2.0, 1.5])
    plan = plan_on(adjacency(5, src, dst, w), np.array([4]))
    assert plan.distance.tolist() == [3.5, 3.5, 3.5, 1.5, 0.0]


def test_duplicate_edges_keep_minimum_not_sum():
    src = np.array([0, 0, 1])
    dst = np.array([1, 1, 0])
    w = np.array([2.0, 0.0, 5.0])
    plan = plan_on(adjacency(2, src, dst, w), np.array([1]))
    assert plan.distance.tolist() == [0.0, 0.0]


def test_two_hop_skips_equal_distance_duplicates():
    # Path from 0: 0 -(0)- 1 -(0)- 2 -(1)- 3 -(0)- 4 -(2)- 5(goal). Node 0's duplicates 1, 2
    # share its d; the 2-hop node is 3, and from 3 it is 5 (4 is 3's duplicate).
    src = np.array([0, 1, 2, 3, 4])
    dst = np.array([1, 2, 3, 4, 5])
    w = np.array([0.0, 0.0, 1.0, 0.0, 2.0])
    plan = plan_on(adjacency(6, src, dst, w), np.array([5]))
    assert plan.path(0) == [0, 1, 2, 3, 4, 5]
    assert plan.two_hop(0) == 3
    assert plan.two_hop(3) == 5
    assert plan.two_hop(5) == NO_NODE  # at the goal nothing is strictly closer


def test_unreachable_nodes_are_inf_and_have_no_two_hop():
    src, dst, w = np.array([0, 2]), np.array([1, 3]), np.array([1.0, 1.0])
    plan = plan_on(adjacency(4, src, dst, w), np.array([1]))
    assert plan.distance[0] == 1.0
    assert np.isinf(plan.distance[2]) and np.isinf(plan.distance[3])
    assert plan.path(2) == [] and plan.two_hop(2) == NO_NODE


def test_no_goal_nodes_is_a_clear_error():
    with pytest.raises(MapError, match="goal object 42"):
        plan_on(adjacency(2, np.array([0]), np.array([1]), np.array([1.0])), np.array([]), 42)
