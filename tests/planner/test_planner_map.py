"""Map builder on a synthetic teach run, Delaunay edges, zero-weight association, map file."""

from __future__ import annotations

import itertools

import msgpack
import numpy as np
import pytest
from scipy.sparse.csgraph import connected_components

from services.planner.builder import build_map, delaunay_edges
from services.planner.synthetic import corridor_traversal
from shared.mapfile import load_map, save_map
from shared.topomap import MapError
from shared.topoplan import adjacency


@pytest.fixture(scope="module")
def teach():
    return corridor_traversal(steps=12, objects_per_side=8, seed=3)


@pytest.fixture(scope="module")
def topo(teach):
    return build_map(teach, source="synthetic")


def brute_force_delaunay(p: np.ndarray) -> set[tuple[int, int]]:
    """Edges of all triangles whose circumcircle holds no other point (empty-circle test)."""
    edges: set[tuple[int, int]] = set()
    for i, j, k in itertools.combinations(range(len(p)), 3):
        a, b, c = p[i], p[j], p[k]
        det = 2 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
        if abs(det) < 1e-9:
            continue
        sq = (a**2).sum(), (b**2).sum(), (c**2).sum()
        ux = (sq[0] * (b[1] - c[1]) + sq[1] * (c[1] - a[1]) + sq[2] * (a[1] - b[1])) / det
        uy = (sq[0] * (c[0] - b[0]) + sq[1] * (a[0] - c[0]) + sq[2] * (b[0] - a[0])) / det
        r2 = (a[0] - ux) ** 2 + (a[1] - uy) ** 2
        others = np.delete(p, [i, j, k], axis=0)
        if np.all(((others - (ux, uy)) ** 2).sum(axis=1) >= r2 * (1 - 1e-9)):
            edges.update({(i, j), (j, k), (i, k)})
    return edges


def test_every_object_seen_has_nodes(teach, topo):
    for t in range(teach.instances.shape[0]):
        ids, counts = np.unique(teach.instances[t], return_counts=True)
        seen = set(ids[(ids >= 10) & (counts >= 20)].tolist())
        assert seen == set(topo.node_instance[topo.node_image == t].tolist()), t
    assert topo.num_nodes > 50


def test_node_points_are_the_object_centres(teach, topo):
    # Unclipped squares back-project to their true centre up to pixel rounding.
    err = [
        np.linalg.norm(topo.node_point[n] - teach.objects[int(topo.node_instance[n])])
        for n in range(topo.num_nodes)
        if topo.node_area[n] > 400
    ]
    assert len(err) > 10 and np.median(err) < 0.05


def test_intra_image_edges_equal_the_delaunay_edges(topo):
    same = topo.node_image[topo.edge_src] == topo.node_image[topo.edge_dst]
    for t in range(topo.num_images):
        nodes = topo.nodes_of_image(t)
        local = {int(n): i for i, n in enumerate(nodes)}
        got = {
            tuple(sorted((local[int(a)], local[int(b)])))
            for a, b in zip(topo.edge_src[same], topo.edge_dst[same], strict=True)
            if int(a) in local
        }
        centers = topo.node_center[nodes].astype(np.float64)
        want = (
            brute_force_delaunay(centers)
            if len(nodes) > 3
            else set(itertools.combinations(range(len(nodes)), 2))
        )
        assert got == want, t
    # Intra-image weights are the 3D distances.
    a, b = topo.edge_src[same], topo.edge_dst[same]
    np.testing.assert_allclose(
        topo.edge_weight[same], np.linalg.norm(topo.node_point[a] - topo.node_point[b], axis=1)
    )


def test_zero_weight_edges_join_exactly_the_nodes_of_one_object(topo):
    zero = topo.edge_weight == 0
    assert np.all(topo.node_image[topo.edge_src[zero]] != topo.node_image[topo.edge_dst[zero]])
    assert np.all(
        topo.node_instance[topo.edge_src[zero]] == topo.node_instance[topo.edge_dst[zero]]
    )
    only_zero = adjacency(
        topo.num_nodes, topo.edge_src[zero], topo.edge_dst[zero], topo.edge_weight[zero]
    )
    only_zero.data[:] = 1.0  # connectivity only
    n_comp, labels = connected_components(only_zero, directed=False)
    assert n_comp == np.unique(topo.node_instance).size
    for inst in np.unique(topo.node_instance):
        assert np.unique(labels[topo.node_instance == inst]).size == 1


def test_small_and_degenerate_images():
    assert delaunay_edges(np.array([[0.0, 0], [1, 0], [0, 1]])) == [(0, 1), (0, 2), (1, 2)]
    assert delaunay_edges(np.array([[5.0, 5]])) == []
    # Collinear: Qhull fails; fall back to a chain along the line.
    assert delaunay_edges(np.array([[3.0, 1], [0, 1], [2, 1], [1, 1]])) == [(0, 2), (1, 3), (2, 3)]
    # A coincident point is joined to the vertex Qhull merged it into: nothing is isolated.
    pts = np.array([[0.0, 0], [4, 0], [0, 4], [4, 4], [4, 4]])
    used = {i for e in delaunay_edges(pts) for i in e}
    assert used == set(range(5))


def test_masks_round_trip(teach, topo):
    for n in range(0, topo.num_nodes, 7):
        t, inst = int(topo.node_image[n]), int(topo.node_instance[n])
        np.testing.assert_array_equal(topo.mask(n), teach.instances[t] == inst)


def test_save_load_round_trip(tmp_path, topo):
    path = save_map(topo, tmp_path / "m.map")
    back = load_map(path)
    for name in (
        "node_image",
        "node_instance",
        "node_point",
        "node_center",
        "edge_src",
        "edge_dst",
        "edge_weight",
        "image_poses",
    ):
        np.testing.assert_array_equal(getattr(back, name), getattr(topo, name))
    np.testing.assert_array_equal(back.mask(5), topo.mask(5))
    assert back.intrinsics == topo.intrinsics and back.camera_height == topo.camera_height
    assert back.scene_seed == topo.scene_seed and back.builder_version == topo.builder_version
    assert back.scene_version == topo.scene_version
    topo.scene_version = 2
    assert load_map(save_map(topo, tmp_path / "v2.map")).scene_version == 2


def test_corrupt_file_names_the_file(tmp_path, topo):
    path = save_map(topo, tmp_path / "bad.map")
    path.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(MapError, match="bad.map"):
        load_map(path)
    (tmp_path / "junk.map").write_bytes(b"\xc1\xc1 not msgpack")
    with pytest.raises(MapError, match="junk.map"):
        load_map(tmp_path / "junk.map")
    with pytest.raises(MapError, match="missing.map.*check the path"):
        load_map(tmp_path / "missing.map")


def test_wrong_version_names_file_and_version(tmp_path, topo):
    path = save_map(topo, tmp_path / "old.map")
    doc = msgpack.unpackb(path.read_bytes())
    doc["version"] = 99
    path.write_bytes(msgpack.packb(doc))
    with pytest.raises(MapError, match=r"old.map: version 99.*rebuild"):
        load_map(path)


def test_inconsistent_arrays_are_rejected(tmp_path, topo):
    path = save_map(topo, tmp_path / "edges.map")
    doc = msgpack.unpackb(path.read_bytes())
    src = np.frombuffer(doc["arrays"]["edge_src"]["data"], np.int32).copy()
    src[0] = 10**6
    doc["arrays"]["edge_src"]["data"] = src.tobytes()
    path.write_bytes(msgpack.packb(doc))
    with pytest.raises(MapError, match="edges.map.*edge endpoint"):
        load_map(path)


def test_images_sharing_no_object_are_bridged_along_the_route():
    """Around a corner the camera sees only new objects: the route must stay one graph."""
    from services.planner.builder import ImageNodes, bridge_edges

    images = [
        ImageNodes(0, np.array([0, 1]), np.array([10, 11], np.int32)),
        ImageNodes(1, np.array([], np.int64), np.array([], np.int32)),  # walls only
        ImageNodes(2, np.array([2, 3]), np.array([12, 13], np.int32)),
        ImageNodes(3, np.array([4]), np.array([12], np.int32)),
    ]
    points = np.array([[0, 0, 0], [1, 0, 0], [3, 0, 0], [5, 0, 0], [3, 0, 0.0]])
    intra = [(0, 1, 1.0), (2, 3, 2.0), (2, 4, 0.0)]
    bridges = bridge_edges(images, points, intra)
    # image 2 joins image 0 (the empty image 1 is skipped) at the nearest points; image 3
    # already reaches image 2 through object 12, so it needs no bridge
    assert sorted(bridges) == [(1, 2, 2.0), (1, 3, 4.0)]
    adj = adjacency(5, *np.array([(a, b, w) for a, b, w in intra + bridges]).T)
    assert connected_components(adj, directed=False)[0] == 1


def test_a_view_looking_back_reaches_the_goal_through_the_view_ahead_at_its_place():
    """A teach run with a back view after every frame: the back views share objects only with
    each other, so without same-place edges their way to the goal runs back along their chain
    to where the route started; with them it turns round at the robot's own place."""
    from services.planner.builder import ImageNodes, bridge_edges, same_place_edges
    from shared.topoplan import plan_on

    # images 0, 2, 4 look ahead from x = 0, 1, 2; images 1, 3, 5 look back from the same places
    poses = np.array([[x, 0.0, yaw] for x in (0.0, 1.0, 2.0) for yaw in (0.0, np.pi)])
    images = [
        ImageNodes(0, np.array([0]), np.array([10], np.int32)),  # object 10, far ahead
        ImageNodes(1, np.array([1, 2]), np.array([30, 31], np.int32)),  # behind the start
        ImageNodes(2, np.array([3, 4]), np.array([10, 11], np.int32)),
        ImageNodes(3, np.array([5, 6]), np.array([30, 31], np.int32)),
        ImageNodes(4, np.array([7, 8]), np.array([11, 12], np.int32)),  # 12: the goal
        ImageNodes(5, np.array([9, 10]), np.array([30, 31], np.int32)),
    ]
    o10, o11, o12, o30, o31 = (5, 3, 0), (2.5, 0.5, 0), (3.5, 0, 0), (-3, 0.5, 0), (-3, -0.5, 0)
    points = np.array([o10, o30, o31, o10, o11, o30, o31, o11, o12, o30, o31], np.float64)
    intra = [(1, 2, 1.0), (3, 4, 3.536), (5, 6, 1.0), (7, 8, 1.118), (9, 10, 1.0)]
    same = [(0, 3), (4, 7), (1, 5), (5, 9), (2, 6), (6, 10)]
    edges = intra + [(a, b, 0.0) for a, b in same]

    place = same_place_edges(images, points, poses, camera_height=0.0)

    def d(a, b) -> float:
        return float(np.linalg.norm(np.subtract(a, b)))

    # each back view's nodes joined to the node of the view ahead nearest the camera, by the
    # way through the camera's place; views of different places are not joined
    c0, c1, c2 = (0, 0, 0), (1, 0, 0), (2, 0, 0)
    assert sorted(place) == [
        (0, 1, pytest.approx(d(o10, c0) + d(c0, o30))),
        (0, 2, pytest.approx(d(o10, c0) + d(c0, o31))),
        (4, 5, pytest.approx(d(o11, c1) + d(c1, o30))),
        (4, 6, pytest.approx(d(o11, c1) + d(c1, o31))),
        (7, 9, pytest.approx(d(o11, c2) + d(c2, o30))),
        (7, 10, pytest.approx(d(o11, c2) + d(c2, o31))),
    ]

    def plan(extra: list) -> object:
        # as build_map: bridges where association leaves a gap, ahead and back apart, then
        # the links of each place
        e = edges + bridge_edges(images, points, edges, poses) + extra
        a = np.array(e, np.float64)
        return plan_on(adjacency(11, a[:, 0].astype(int), a[:, 1].astype(int), a[:, 2]), [8])

    before, after = plan([]), plan(place)
    # from the back view at x = 2 (node 9): before, the way runs back to the start's image 0
    assert before.two_hop(9) == 0
    assert before.distance[9] == pytest.approx(d(o10, o30) + 3.536 + 1.118)
    # after, it turns round at its place or the one before (both reach object 11 ahead: node
    # 7 or 4), at most the way round at its own place, and far shorter
    assert after.two_hop(9) in (4, 7)
    assert after.distance[9] == pytest.approx(d(o30, c1) + d(c1, o11) + 1.118)
    assert after.distance[9] <= d(o30, c2) + d(c2, o11) + 1.118 < before.distance[9] - 5
    # the nodes of the forward views keep their distances
    for n in (0, 3, 4, 7, 8):
        assert after.distance[n] == before.distance[n]


def test_with_back_views_the_views_ahead_keep_the_distances_of_a_map_without_them():
    """A sharp left turn: the two views ahead share no object, the two views back do (an
    object behind both places). The way ahead must be bridged between the views ahead, as in
    a map without back views; linked through the views back, it would run round behind."""
    from services.planner.synthetic import traversal_of
    from shared.topoplan import plan_to_object

    objects = {  # ahead of the first place, ahead after the turn (60: the goal), behind both
        40: np.array([2.0, 0.1, 0.6]),
        41: np.array([2.0, -0.6, 0.5]),
        50: np.array([0.2, 2.0, 0.6]),
        60: np.array([0.9, 2.2, 0.5]),
        70: np.array([-1.0, -1.5, 0.6]),
    }
    ahead = np.array([[0.0, 0.0, 0.0], [0.4, 0.0, np.radians(80)]])
    back = ahead + [0.0, 0.0, np.pi]
    alone = build_map(traversal_of(objects, ahead), structure_ids=(1, 2))
    both = build_map(
        traversal_of(objects, np.stack([ahead, back], axis=1).reshape(-1, 3)),
        structure_ids=(1, 2),
        link_same_place=True,
    )
    seen = [set(both.node_instance[both.node_image == i].tolist()) for i in range(4)]
    assert seen == [{40, 41}, {70}, {50, 60}, {70}]  # the case: ahead apart, behind shared

    def by_object(topo, image: int) -> dict[int, float]:
        plan = plan_to_object(topo, 60)
        nodes = np.flatnonzero(topo.node_image == image)
        return {int(topo.node_instance[n]): float(plan.distance[n]) for n in nodes}

    # the views ahead (images 0 and 2 with back views, 0 and 1 without) keep their distances
    assert by_object(both, 0) == pytest.approx(by_object(alone, 0))
    assert by_object(both, 2) == pytest.approx(by_object(alone, 1))
    # and the view back at the first place reaches the goal by turning round there
    start_back = by_object(both, 1)[70]
    assert start_back < min(by_object(both, 0).values()) + 2 * np.linalg.norm(objects[70][:2])


def test_each_view_is_bridged_from_the_latest_one_facing_its_way():
    from services.planner.builder import ImageNodes, facing_pairs

    poses = np.array([[0, 0, 0.0], [0, 0, np.pi], [0.4, 0, 0.2], [0.4, 0, -3.0], [0.8, 0, 1.2]])
    images = [ImageNodes(i, np.array([i]), np.array([i], np.int32)) for i in range(5)]
    pairs = [(a.image, b.image) for a, b in facing_pairs(images, poses)]
    # the first view back has no earlier view its way: the one just before it; image 4 turns
    # 58° from image 2 (within 90°), and image 3 (-3.0 rad) faces away from it
    assert pairs == [(0, 1), (0, 2), (1, 3), (2, 4)]
