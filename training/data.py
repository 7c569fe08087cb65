"""Training data from the simulator (`intentreact train data`).

Per development scene (seed < 100000) and teach route: render the teach run at the mapping
camera height (services.sim.traversal, as the evaluation does), build the topological map, then sample robot states along and around the
route (lateral offsets, heading perturbations up to a full reversal so that recovery states
are plentiful), render the robot camera, run GT perception and the planner in-process (their
logic classes, no Zenoh) and label the next 10 expert waypoints along the state's own geodesic.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shared.conventions import MAP_SUFFIX, N_WAYPOINTS, WAYPOINT_SPACING
from training.dataset import Samples, concat, pack_sample, save_shard
from training.labels import descend, waypoint_labels


@dataclass(frozen=True)
class DataConfig:
    routes_per_scene: int = 2
    states_per_route: int = 100
    lateral_sigma: float = 0.35  # metres, clipped to +-lateral_max
    lateral_max: float = 1.0
    # heading perturbation mixture: small jitter / up to +-90 deg / anything up to a reversal
    heading_mix: tuple[float, float, float] = (0.35, 0.35, 0.30)
    jitter_deg: float = 20.0
    min_clearance: float = 0.2  # metres from obstacles for a sampled state (robot radius 0.18)


def sample_state(
    rng: np.random.Generator, route: np.ndarray, geo, cfg: DataConfig
) -> np.ndarray | None:
    """A robot pose near the route: lateral offset + heading perturbation, or None if not free."""
    x, y, yaw = route[int(rng.integers(len(route)))]
    off = float(np.clip(rng.normal(0.0, cfg.lateral_sigma), -cfg.lateral_max, cfg.lateral_max))
    px, py = x - off * math.sin(yaw), y + off * math.cos(yaw)
    cell = geo.occupancy.to_cell(np.array([px, py]))[0]
    if not (0 <= cell[0] < geo.free.shape[0] and 0 <= cell[1] < geo.free.shape[1]):
        return None
    if not geo.free[cell[0], cell[1]] or geo.clearance[cell[0], cell[1]] < cfg.min_clearance:
        return None
    kind = rng.choice(3, p=np.asarray(cfg.heading_mix) / sum(cfg.heading_mix))
    if kind == 0:
        dyaw = rng.normal(0.0, math.radians(cfg.jitter_deg))
    elif kind == 1:
        dyaw = rng.uniform(-math.pi / 2, math.pi / 2)
    else:
        dyaw = rng.uniform(-math.pi, math.pi)
    return np.array([px, py, math.atan2(math.sin(yaw + dyaw), math.cos(yaw + dyaw))])


def scene_samples(seed: int, cfg: DataConfig) -> Samples:
    """All samples of one scene (deterministic in seed and cfg); routes the planner cannot
    plan on are skipped, and the scene fails only when none is usable."""
    from services.sim.episodes import make_episodes
    from services.sim.geodesic import Geodesic
    from services.sim.scene import generate_scene
    from services.sim.world import Simulator

    scene = generate_scene(seed)
    geo = Geodesic(scene)
    sim = Simulator(scene)
    rng = np.random.default_rng([seed, 7])
    episodes = make_episodes(seed, "imitate", cfg.routes_per_scene, geodesic=geo)
    parts: list[Samples] = []
    skipped: list[str] = []
    try:
        with tempfile.TemporaryDirectory(prefix="ir-data-") as tmp:
            for k, ep in enumerate(episodes):
                rows = route_samples(
                    sim, geo, ep, Path(tmp) / f"map{k}{MAP_SUFFIX}", rng, cfg, skipped
                )
                if rows:
                    parts.append(_pack(rows, seed))
    finally:
        sim.close()
    if not parts:
        raise RuntimeError(f"scene {seed}: no usable route ({'; '.join(skipped)})")
    return concat(parts)


def route_samples(
    sim, geo, ep, map_path: Path, rng: np.random.Generator, cfg: DataConfig, skipped: list[str]
) -> list:
    """(guidance, labels, pose) rows of one teach route, through the real perception and
    planner logic on the map built exactly as the evaluation builds it."""
    from services.perception.config import PerceptionConfig
    from services.perception.logic import PerceptionLogic
    from services.planner.builder import build_map
    from services.planner.config import PlannerConfig
    from services.planner.logic import PlannerLogic
    from services.sim.traversal import render_traversal
    from shared.mapfile import save_map
    from shared.messages import CameraFrame, Guidance

    trav = render_traversal(sim, ep.teach_route, look_at=ep.goal_xy, look_object=ep.goal_object)
    save_map(build_map(trav, source=f"episode {ep.episode_id}"), map_path)
    perception = PerceptionLogic(PerceptionConfig(map_path=str(map_path)))
    planner = PlannerLogic(PlannerConfig(map_path=str(map_path), goal_object=ep.goal_object))
    if planner.plan is None:
        skipped.append(f"{ep.episode_id}: {planner.last_error}")
        return []
    field_grid = geo.object_distance_field(ep.goal_object)
    field_nodes = field_grid[geo.cells[:, 0], geo.cells[:, 1]]
    rows = []
    tries = 0
    while len(rows) < cfg.states_per_route and tries < 5 * cfg.states_per_route:
        tries += 1
        pose = sample_state(rng, ep.teach_route, geo, cfg)
        if pose is None:
            continue
        if not 0 < geo.distance_to_object(tuple(pose[:2]), ep.goal_object) < np.inf:
            continue  # inside the goal region (the episode is over) or unreachable
        obs = sim.render(pose)
        frame = CameraFrame(
            depth=obs.depth,
            instances=obs.instances,
            intrinsics=obs.intrinsics,
            camera_height=obs.camera_height,
            pose=tuple(map(float, pose)),
        )
        g = next(m for _, m in planner.guide(perception.objects(frame)) if isinstance(m, Guidance))
        path = descend(geo, field_nodes, pose[:2], max_length=N_WAYPOINTS * WAYPOINT_SPACING + 0.6)
        rows.append((g, waypoint_labels(path, pose), pose))
    return rows


def _pack(rows: list, seed: int) -> Samples:
    packed = [pack_sample(np.asarray(g.instances), g.instance_ids, g.distances) for g, _, _ in rows]
    k = max([d.size for _, d in packed] + [1])
    dist = np.full((len(rows), k), np.nan, np.float32)
    for i, (_, d) in enumerate(packed):
        dist[i, : d.size] = d
    return Samples(
        index=np.stack([ix for ix, _ in packed]),
        distances=dist,
        outlier=np.array([g.outlier for g, _, _ in rows], np.float32),
        intent=np.array(
            [g.intent if g.intent_valid else (0.0, 0.0) for g, _, _ in rows], np.float32
        ),
        intent_valid=np.array([g.intent_valid for g, _, _ in rows], bool),
        remaining=np.array([g.remaining for g, _, _ in rows], np.float32),
        waypoints=np.stack([w for _, w, _ in rows]),
        scene_seed=np.full(len(rows), seed, np.int32),
        pose=np.stack([p for _, _, p in rows]),
    )


def _work(args: tuple[int, DataConfig, str]) -> tuple[int, int, float]:
    seed, cfg, out = args
    t0 = time.perf_counter()
    s = scene_samples(seed, cfg)
    save_shard(Path(out) / f"scene{seed:05d}.npz", s)
    return seed, len(s), time.perf_counter() - t0


def generate(seeds: list[int], out_dir: str | Path, cfg: DataConfig, workers: int = 2) -> dict:
    """One shard per scene under out_dir (existing shards are kept: reruns resume)."""
    from tqdm import tqdm

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    todo = [s for s in seeds if not (out / f"scene{s:05d}.npz").exists()]
    t0 = time.perf_counter()
    total, failed = 0, {}
    jobs = [(s, cfg, str(out)) for s in todo]
    # spawn: a fresh interpreter per worker owns its own GL context (fork would share it)
    with mp.get_context("spawn").Pool(workers) as pool, tqdm(total=len(jobs), unit="scene") as bar:
        for res in pool.imap_unordered(_safe_work, jobs):
            if isinstance(res, str):
                seed, _, why = res.partition(":")
                failed[int(seed)] = why
            else:
                total += res[1]
                bar.set_postfix(samples=total)
            bar.update()
    return {
        "scenes": len(todo) - len(failed),
        "samples": total,
        "seconds": time.perf_counter() - t0,
        "failed": failed,
    }


def _safe_work(args: tuple[int, DataConfig, str]) -> tuple[int, int, float] | str:
    try:
        return _work(args)
    except Exception as exc:  # one bad scene must not lose the whole run: report it by seed
        return f"{args[0]}:{type(exc).__name__}: {exc}"
