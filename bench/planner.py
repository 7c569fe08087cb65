"""Planner benchmark: one-to-all Dijkstra on a ~10,000-node map (scipy vs networkx in the same
run), per-frame guidance latency after the cached Dijkstra, map build time per frame.

    .venv/bin/python bench/planner.py [--nodes 10000] [--repeats 20]

Targets: Dijkstra <= 10 ms, per-frame guidance <= 1 ms. ObjectReact reports 112 ms for 10,252
nodes (networkx)."""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import networkx as nx
import numpy as np

from services.planner.builder import build_map, delaunay_edges
from services.planner.config import PlannerConfig
from services.planner.guidance import frame_guidance
from services.planner.logic import PlannerLogic
from services.planner.synthetic import corridor_traversal
from shared import keys
from shared.mapfile import save_map
from shared.messages import PerceptionObjects
from shared.topomap import PackedMasks, TopoMap
from shared.topoplan import adjacency, plan_on


def synthetic_map(n_nodes: int, per_image: int = 12, seed: int = 0) -> TopoMap:
    """Images of `per_image` objects walking along a line; each object is seen in ~4
    consecutive images (zero-weight duplicate chains), Delaunay within each image."""
    rng = np.random.default_rng(seed)
    n_images = n_nodes // per_image
    n_objects = n_images * per_image // 4 + per_image
    obj_xy = np.stack(
        [np.sort(rng.uniform(0, n_images * 0.4, n_objects)), rng.uniform(-2, 2, n_objects)], 1
    )
    images, inst, pts, centers = [], [], [], []
    src, dst, w = [], [], []
    last: dict[int, int] = {}
    for t in range(n_images):
        first = int(np.searchsorted(obj_xy[:, 0], t * 0.4 - 0.2))
        ids = np.arange(first, min(first + per_image, n_objects))
        base = len(images)
        c = rng.uniform(0, 320, (ids.size, 2))
        for k, oid in enumerate(ids.tolist()):
            images.append(t)
            inst.append(oid + 10)
            pts.append([*obj_xy[oid], 0.5])
            centers.append(c[k])
            if oid in last:
                src.append(last[oid]), dst.append(base + k), w.append(0.0)
            last[oid] = base + k
        p = np.array(pts[base:])
        for i, j in delaunay_edges(c):
            src.append(base + i), dst.append(base + j), w.append(float(np.linalg.norm(p[i] - p[j])))
    n = len(images)
    m = np.ones((1, 1), bool)
    return TopoMap(
        node_image=np.array(images, np.int32),
        node_instance=np.array(inst, np.int32),
        node_point=np.array(pts, float),
        node_center=np.array(centers, np.float32),
        node_area=np.ones(n, np.int32),
        masks=PackedMasks(
            np.tile([0, 0, 1, 1], (n, 1)).astype(np.int32),
            np.arange(n + 1, dtype=np.int64),
            np.repeat(np.packbits(m.ravel()), n),
        ),
        edge_src=np.array(src, np.int32),
        edge_dst=np.array(dst, np.int32),
        edge_weight=np.array(w, float),
        image_poses=np.stack(
            [np.arange(n_images) * 0.4, np.zeros(n_images), np.zeros(n_images)], 1
        ),
        image_shape=(1, 1),
        intrinsics=(160.0, 160.0, 160.0, 120.0),
        camera_height=1.3,
        scene_seed=0,
    )


def ms(fn, repeats: int) -> tuple[float, float]:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times), min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, default=10_000)
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()

    topo = synthetic_map(args.nodes)
    goal_obj = int(topo.node_instance[-1])
    goals = topo.nodes_of_object(goal_obj)
    adj = adjacency(topo.num_nodes, topo.edge_src, topo.edge_dst, topo.edge_weight)
    zero = int((topo.edge_weight == 0).sum())
    print(
        f"map: {topo.num_nodes} nodes, {topo.edge_src.size} edges ({zero} zero-weight), {topo.num_images} images"
    )

    med, best = ms(lambda: plan_on(adj, goals, goal_obj), args.repeats)
    print(
        f"scipy one-to-all Dijkstra:    median {med:7.2f} ms  min {best:7.2f} ms   (target <= 10 ms)"
    )
    t_adj, _ = ms(
        lambda: adjacency(topo.num_nodes, topo.edge_src, topo.edge_dst, topo.edge_weight), 5
    )
    print(f"CSR adjacency build (once per map): {t_adj:.2f} ms")

    g = nx.Graph()
    g.add_nodes_from(range(topo.num_nodes))
    for a, b, c in zip(
        topo.edge_src.tolist(), topo.edge_dst.tolist(), topo.edge_weight.tolist(), strict=True
    ):
        if not g.has_edge(a, b) or g[a][b]["weight"] > c:
            g.add_edge(a, b, weight=c)
    med_nx, best_nx = ms(
        lambda: nx.multi_source_dijkstra(g, set(goals.tolist())), max(3, args.repeats // 4)
    )
    print(
        f"networkx multi-source Dijkstra: median {med_nx:7.2f} ms  min {best_nx:7.2f} ms   (ratio {med_nx / med:.0f}x)"
    )
    plan = plan_on(adj, goals, goal_obj)
    ref = nx.multi_source_dijkstra_path_length(g, set(goals.tolist()))
    ok = all(abs(plan.distance[k] - v) < 1e-9 for k, v in ref.items())
    print(f"distances equal networkx: {ok}")

    rng = np.random.default_rng(1)
    frames = []
    for _ in range(200):
        t = int(rng.integers(0, topo.num_images))
        nodes = topo.nodes_of_image(t)
        frames.append(([[int(n)] for n in nodes], [t], tuple(topo.image_poses[t])))
    lat = []
    for matched, loc, pose in frames:
        t0 = time.perf_counter()
        frame_guidance(topo, plan, matched, loc, pose, 1000.0)
        lat.append((time.perf_counter() - t0) * 1e3)
    print(
        f"per-frame guidance (cached Dijkstra, {len(frames[0][0])} instances): median {statistics.median(lat):.3f} ms  p99 {np.percentile(lat, 99):.3f} ms   (target <= 1 ms)"
    )

    with tempfile.TemporaryDirectory() as d:
        logic = PlannerLogic(
            PlannerConfig(map_path=str(save_map(topo, Path(d) / "bench.map")), goal_object=goal_obj)
        )
        msgs = [
            PerceptionObjects(
                instances=np.zeros((60, 80), np.int32),
                instance_ids=list(range(len(m))),
                matched_nodes=m,
                pose=pose,
                localized_image=loc[0],
                localized_images=loc,
            )
            for m, loc, pose in frames
        ]
        lat = []
        for msg in msgs:
            t0 = time.perf_counter()
            logic.handle(keys.OBJECTS, msg, 0.0)
            lat.append((time.perf_counter() - t0) * 1e3)
    print(
        f"PlannerLogic.handle incl. Guidance + 2 Intent messages: median {statistics.median(lat):.3f} ms  p99 {np.percentile(lat, 99):.3f} ms"
    )

    trav = corridor_traversal(steps=60, objects_per_side=12, shape=(240, 320))
    med_b, _ = ms(lambda: build_map(trav), 3)
    topo_b = build_map(trav)
    print(
        f"map build: {med_b / trav.instances.shape[0]:.2f} ms/frame at 240x320 ({topo_b.num_nodes} nodes from {trav.instances.shape[0]} frames)"
    )


if __name__ == "__main__":
    main()
