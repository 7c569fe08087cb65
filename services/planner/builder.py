"""Build a TopoMap from a teach traversal (paper §III-A).

Node 3D point: the mask's pixel centroid (u, v) back-projected with the *median* valid depth
over the mask, not the depth at the centroid pixel — the centroid of a concave or thin object
(a chair, a table with legs) often lands on background, and the median is robust to mask
edges bleeding onto the wall behind. Camera convention of docs/architecture.md.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.spatial import Delaunay, QhullError

from shared.conventions import MIN_MASK_PIXELS, STRUCTURE_IDS
from shared.geometry import wrap_angle
from shared.topomap import BUILDER_VERSION, MapError, PackedMasks, TopoMap

DEFAULT_MIN_MASK_PIXELS = MIN_MASK_PIXELS


class TraversalLike(Protocol):
    """What the builder reads from services.sim.traversal.Traversal (docs/architecture.md)."""

    depth: np.ndarray  # (T, H, W) float32
    instances: np.ndarray  # (T, H, W) int32
    poses: np.ndarray  # (T, 3) float64
    intrinsics: np.ndarray  # (4,)
    camera_height: float
    scene_seed: int


@dataclass
class ImageNodes:
    """The nodes found in one map image, handed to an Association."""

    image: int
    node_ids: np.ndarray  # global node ids
    instance_ids: np.ndarray  # source instance id per node


class Association(Protocol):
    """Decides which nodes of different images are one physical object (weight-0 edges).

    GT setting: equal instance ids. The learned setting (feature matching) implements the same
    call. Returns pairs of global node ids."""

    def __call__(self, images: Sequence[ImageNodes]) -> list[tuple[int, int]]: ...


def gt_association(images: Sequence[ImageNodes]) -> list[tuple[int, int]]:
    """Join the nodes of one instance id as a chain in image order: every object's nodes form
    one zero-weight component with len-1 edges (a clique would grow quadratically)."""
    last: dict[int, int] = {}
    pairs: list[tuple[int, int]] = []
    for img in sorted(images, key=lambda i: i.image):
        for node, inst in zip(img.node_ids.tolist(), img.instance_ids.tolist(), strict=True):
            if inst in last:
                pairs.append((last[inst], node))
            last[inst] = node
    return pairs


def back_project(
    u: float, v: float, depth: float, pose: np.ndarray, intrinsics, camera_height: float
) -> np.ndarray:
    """World (x, y, z) of pixel (u, v) at z-depth `depth` seen from camera pose (x, y, yaw)."""
    fx, fy, cx, cy = (float(k) for k in intrinsics)
    forward = depth
    left = -(u - cx) * depth / fx
    up = camera_height - (v - cy) * depth / fy
    x, y, yaw = (float(p) for p in pose)
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([x + forward * c - left * s, y + forward * s + left * c, up])


def delaunay_edges(centers: np.ndarray) -> list[tuple[int, int]]:
    """Undirected edges (i < j) over 2D points: Delaunay; all pairs when <= 3 points; a chain
    along the main axis when the points are collinear (Qhull refuses them). Points that Qhull
    merged as coincident are joined to the vertex it merged them into."""
    n = len(centers)
    if n <= 3:
        return [(i, j) for i in range(n) for j in range(i + 1, n)]
    try:
        tri = Delaunay(centers)
    except QhullError:
        spread = centers.max(axis=0) - centers.min(axis=0)
        order = np.lexsort(
            (centers[:, 1 - int(np.argmax(spread))], centers[:, int(np.argmax(spread))])
        )
        return sorted(
            (min(a, b), max(a, b))
            for a, b in zip(order[:-1].tolist(), order[1:].tolist(), strict=True)
        )
    edges: set[tuple[int, int]] = set()
    for simplex in tri.simplices:
        a, b, c = (int(k) for k in simplex)
        edges.update({(min(a, b), max(a, b)), (min(b, c), max(b, c)), (min(a, c), max(a, c))})
    for point, _, vertex in tri.coplanar:
        edges.add((min(int(point), int(vertex)), max(int(point), int(vertex))))
    return sorted(edges)


def _find(parent: list[int], i: int) -> int:
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


def bridge_edges(
    per_image: Sequence[ImageNodes],
    points: np.ndarray,
    edges: list[tuple[int, int, float]],
    poses: np.ndarray | None = None,
) -> list[tuple[int, int, float]]:
    """Temporal edges along the teach run where object association leaves it broken.

    Consecutive non-empty images that no chain of shared objects connects (around a corner
    the camera may see only new objects, and walls are not nodes) would split the graph and
    leave the start of the route without any distance to the goal. Each node of the later
    image is joined to the nearest (3D) node of the earlier one, weighted by that distance,
    which keeps d(n) a metric path length along the route.

    With `poses` (a teach run that also looks other ways from each place), an image follows
    the latest earlier one facing within 90° of it (`facing_pairs`), so the views ahead chain
    among themselves and so do the views back; without, the images in order."""
    parent = list(range(len(points)))
    for a, b, _ in edges:
        parent[_find(parent, a)] = _find(parent, b)
    out: list[tuple[int, int, float]] = []
    nonempty = [im for im in per_image if len(im.node_ids)]
    pairs = (
        zip(nonempty, nonempty[1:], strict=False)
        if poses is None
        else facing_pairs(nonempty, poses)
    )
    for prev, cur in pairs:
        roots_prev = {_find(parent, int(n)) for n in prev.node_ids}
        if any(_find(parent, int(n)) in roots_prev for n in cur.node_ids):
            continue
        for n in cur.node_ids:
            dist = np.linalg.norm(points[prev.node_ids] - points[n], axis=1)
            m = int(prev.node_ids[int(np.argmin(dist))])
            out.append((min(m, int(n)), max(m, int(n)), float(dist.min())))
            parent[_find(parent, int(n))] = _find(parent, m)
    return out


def facing_pairs(
    nonempty: Sequence[ImageNodes], poses: np.ndarray
) -> list[tuple[ImageNodes, ImageNodes]]:
    """(earlier, later) for each image after the first: the latest earlier image whose
    heading is within 90° of its own, else the one just before it."""
    out = []
    for k in range(1, len(nonempty)):
        yaw = poses[nonempty[k].image, 2]
        prev = nonempty[k - 1]
        for cand in reversed(nonempty[:k]):
            if abs(wrap_angle(yaw - poses[cand.image, 2])) < np.pi / 2:
                prev = cand
                break
        out.append((prev, nonempty[k]))
    return out


def same_place_edges(
    per_image: Sequence[ImageNodes],
    points: np.ndarray,
    poses: np.ndarray,
    camera_height: float,
    tol: float = 0.01,
) -> list[tuple[int, int, float]]:
    """Edges between images taken at one place (camera positions within `tol` m: a rear
    camera's view, a glance): each node of the later image joined to the node of the earlier
    one nearest the camera, weighted by the way between the two through the camera's place
    (the teach run stood there and saw both), never by the straight line between them.

    Without them, a view looking back along the route reaches the goal only through the
    objects it shares with other back views, a chain that leads back to where the route
    started; with them, its distance is at most the way round at its own place. Through the
    place, not straight: a straight edge from an object behind the start to one far ahead
    would make the way back along the route look shorter than the way forward."""
    out: list[tuple[int, int, float]] = []
    nonempty = [im for im in per_image if len(im.node_ids)]
    for k, cur in enumerate(nonempty):
        cam = np.array([*poses[cur.image, :2], camera_height])
        for prev in nonempty[:k]:
            if np.hypot(*(poses[prev.image, :2] - cam[:2])) > tol:
                continue
            reach = np.linalg.norm(points[prev.node_ids] - cam, axis=1)
            m = int(prev.node_ids[int(np.argmin(reach))])
            for n in cur.node_ids:
                w = float(reach.min() + np.linalg.norm(points[n] - cam))
                out.append((min(m, int(n)), max(m, int(n)), w))
    return out


def build_map(
    traversal: TraversalLike,
    associate: Association = gt_association,
    structure_ids: Iterable[int] = STRUCTURE_IDS,
    min_mask_pixels: int = DEFAULT_MIN_MASK_PIXELS,
    source: str = "",
    link_same_place: bool = False,
) -> TopoMap:
    """Object topological map of one traversal; raises MapError on inconsistent input.
    `link_same_place`: also `same_place_edges` (teach runs with views looking back)."""
    inst_all = np.asarray(traversal.instances)
    depth_all = np.asarray(traversal.depth)
    poses = np.asarray(traversal.poses, np.float64)
    if (
        inst_all.ndim != 3
        or depth_all.shape != inst_all.shape
        or poses.shape != (inst_all.shape[0], 3)
    ):
        raise MapError(
            f"traversal {source!r}: instances {inst_all.shape}, depth {depth_all.shape}, "
            f"poses {poses.shape} do not agree (expected (T,H,W), (T,H,W), (T,3))"
        )
    intrinsics = tuple(float(k) for k in np.asarray(traversal.intrinsics).ravel())
    skip = np.array(sorted(set(int(s) for s in structure_ids)), np.int32)
    h, w = inst_all.shape[1:]
    vv, uu = np.mgrid[0:h, 0:w]

    images: list[int] = []
    instances: list[int] = []
    points: list[np.ndarray] = []
    centers: list[tuple[float, float]] = []
    areas: list[int] = []
    masks: list[np.ndarray] = []
    edges: list[tuple[int, int, float]] = []
    per_image: list[ImageNodes] = []

    for t in range(inst_all.shape[0]):
        inst, depth = inst_all[t], depth_all[t]
        ids, counts = np.unique(inst, return_counts=True)
        keep = (counts >= min_mask_pixels) & ~np.isin(ids, skip)
        first = len(images)
        for inst_id in ids[keep].tolist():
            m = inst == inst_id
            d = depth[m]
            d = d[np.isfinite(d) & (d > 0)]
            if d.size == 0:
                continue  # no usable depth: the node would have no 3D point
            u, v = float(uu[m].mean()), float(vv[m].mean())
            images.append(t)
            instances.append(inst_id)
            points.append(
                back_project(
                    u, v, float(np.median(d)), poses[t], intrinsics, traversal.camera_height
                )
            )
            centers.append((u, v))
            areas.append(int(m.sum()))
            masks.append(m)
        local = np.array(centers[first:], np.float64).reshape(-1, 2)
        pts = np.array(points[first:]).reshape(-1, 3)
        for i, j in delaunay_edges(local):
            edges.append((first + i, first + j, float(np.linalg.norm(pts[i] - pts[j]))))
        per_image.append(
            ImageNodes(t, np.arange(first, len(images)), np.array(instances[first:], np.int32))
        )

    for a, b in associate(per_image):
        edges.append((min(a, b), max(a, b), 0.0))
    pts_all = np.array(points).reshape(-1, 3)
    # bridged before the places are linked, the views ahead among themselves and the views
    # back among theirs: linked first, the two views of a place would count as connected and
    # the way ahead would run through the views behind
    edges += bridge_edges(per_image, pts_all, edges, poses if link_same_place else None)
    if link_same_place:
        edges += same_place_edges(per_image, pts_all, poses, traversal.camera_height)
    edge_arr = np.array(edges, np.float64).reshape(-1, 3)
    topo = TopoMap(
        node_image=np.array(images, np.int32),
        node_instance=np.array(instances, np.int32),
        node_point=np.array(points, np.float64).reshape(-1, 3),
        node_center=np.array(centers, np.float32).reshape(-1, 2),
        node_area=np.array(areas, np.int32),
        masks=PackedMasks.pack(masks),
        edge_src=edge_arr[:, 0].astype(np.int32),
        edge_dst=edge_arr[:, 1].astype(np.int32),
        edge_weight=edge_arr[:, 2].copy(),
        image_poses=poses.copy(),
        image_shape=(int(h), int(w)),
        intrinsics=intrinsics,  # type: ignore[arg-type]
        camera_height=float(traversal.camera_height),
        scene_seed=int(traversal.scene_seed),
        builder_version=BUILDER_VERSION,
        source=source,
        categories={
            int(i): name
            for i in set(instances)
            if (name := getattr(traversal, "categories", {}).get(int(i))) is not None
        },
        scene_version=int(getattr(traversal, "scene_version", 0)),
    )
    topo.check()
    return topo
