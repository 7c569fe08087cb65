"""Training data from the simulator (`intentreact train data`).

Per development scene (seed < 100000), task and teach route: render the teach run at the mapping
camera height (services.sim.traversal, as the evaluation does), build the topological map, then
sample robot states around the route, render the robot camera, run GT perception and the planner
in-process (their logic classes, no Zenoh) and label the next 10 expert waypoints along the
state's own geodesic.

State kinds (`DataConfig.state_mix`, recorded per sample in `Samples.kind`):
route (lateral offsets, heading perturbations up to a full reversal), doorway (inside a door's
opening near the route), near_wall (free but with low clearance) and facing_away (a heading
reversal on the route). The default (version 1, route only) reproduces the shipped data.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import tempfile
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from services.sim.expert import expert_labels, goal_field
from shared.conventions import MAP_SUFFIX
from training.dataset import STATE_KINDS, Samples, concat, pack_with_ids, save_shard

SAMPLED_KINDS = STATE_KINDS[:4]  # route, doorway, near_wall, facing_away
# tasks whose teach route differs (opposite re-uses imitate's route with a turned start heading;
# facing_away states cover that)
TEACH_TASKS = ("imitate", "alt_goal", "shortcut", "reverse")
LOCALIZERS = ("position", "pose", "shared")
SCENE_VERSIONS = (1, 2)
CONFIG_FILE = "data_config.json"  # written next to the shards: a rerun must not mix configs


@dataclass(frozen=True)
class DataConfig:
    routes_per_scene: int = 2  # teach routes (maps) per scene and task
    states_per_route: int = 100
    lateral_sigma: float = 0.35  # metres, clipped to +-lateral_max
    lateral_max: float = 1.0
    # heading perturbation mixture: small jitter / up to +-90 deg / anything up to a reversal
    heading_mix: tuple[float, float, float] = (0.35, 0.35, 0.30)
    jitter_deg: float = 20.0
    min_clearance: float = 0.2  # metres from obstacles for a sampled state (robot radius 0.18)
    scene_version: int = 1  # services.sim.scene.generate_scene version
    tasks: tuple[str, ...] = ("imitate",)  # teach-route tasks, from TEACH_TASKS
    # GT localiser of the perception logic; None = "position" for version 2 (HM3D-like scenes:
    # ObjectReact's GT localiser), PerceptionConfig's default ("pose") for version 1
    localize: str | None = None
    # share of states per kind, in SAMPLED_KINDS order (route, doorway, near_wall, facing_away)
    state_mix: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    near_wall_clearance: float = 0.32  # near_wall: min_clearance <= clearance < this
    near_route_m: float = 1.5  # doorway and near_wall states lie within this of the teach route
    doorway_depth: float = 0.5  # metres either side of a door's wall line
    reversal_sigma_deg: float = 25.0  # facing_away: heading = route heading + 180 deg +- this

    def __post_init__(self) -> None:
        if self.scene_version not in SCENE_VERSIONS:
            raise ValueError(
                f"DataConfig.scene_version={self.scene_version!r}: choose one of {SCENE_VERSIONS}"
            )
        bad = [t for t in self.tasks if t not in TEACH_TASKS]
        if bad or not self.tasks:
            raise ValueError(
                f"DataConfig.tasks={self.tasks!r}: choose from {TEACH_TASKS} (opposite re-uses "
                "imitate's route; facing_away states cover it)"
            )
        if self.localize is not None and self.localize not in LOCALIZERS:
            raise ValueError(f"DataConfig.localize={self.localize!r}: choose one of {LOCALIZERS}")
        mix = np.asarray(self.state_mix, np.float64)
        if mix.shape != (len(SAMPLED_KINDS),) or (mix < 0).any() or mix.sum() <= 0:
            raise ValueError(
                f"DataConfig.state_mix={self.state_mix!r}: {len(SAMPLED_KINDS)} non-negative "
                f"weights for {SAMPLED_KINDS}, not all zero"
            )
        if self.routes_per_scene < 1 or self.states_per_route < 1:
            raise ValueError(
                f"DataConfig routes_per_scene={self.routes_per_scene!r} and "
                f"states_per_route={self.states_per_route!r} must be >= 1"
            )
        if not self.min_clearance < self.near_wall_clearance:
            raise ValueError(
                f"DataConfig.near_wall_clearance={self.near_wall_clearance!r} must exceed "
                f"min_clearance={self.min_clearance!r}"
            )

    @property
    def localizer(self) -> str:
        if self.localize is not None:
            return self.localize
        return "position" if self.scene_version == 2 else "pose"

    def quota(self) -> list[int]:
        """States per kind for one route: largest-remainder rounding of the mix."""
        mix = np.asarray(self.state_mix, np.float64) / sum(self.state_mix)
        raw = mix * self.states_per_route
        n = np.floor(raw).astype(int)
        for i in np.argsort(-(raw - n), kind="stable")[: self.states_per_route - int(n.sum())]:
            n[i] += 1
        return [int(k) for k in n]


# version 2 defaults: every teach task, one route each, a quarter of the states hard cases
V2_DEFAULTS: dict = {
    "routes_per_scene": 1,
    "states_per_route": 60,
    "tasks": TEACH_TASKS,
    "state_mix": (0.5, 0.2, 0.15, 0.15),
}


def data_config(scene_version: int = 1, **overrides: object) -> DataConfig:
    """DataConfig with the defaults of `scene_version` (1: the shipped data) and overrides
    (None values are ignored, so CLI options left out keep the version's default)."""
    base = DataConfig(scene_version=scene_version)
    if scene_version == 2:
        base = replace(base, **V2_DEFAULTS)
    return replace(base, **{k: v for k, v in overrides.items() if v is not None})


def parse_mix(spec: str) -> tuple[float, float, float, float]:
    """'route=0.5,doorway=0.2,near_wall=0.15,facing_away=0.15' (missing kinds weigh 0)."""
    weights = dict.fromkeys(SAMPLED_KINDS, 0.0)
    for part in filter(None, (p.strip() for p in spec.split(","))):
        name, _, value = part.partition("=")
        if name not in weights:
            raise ValueError(f"state mix {spec!r}: unknown kind {name!r}; use {SAMPLED_KINDS}")
        try:
            weights[name] = float(value)
        except ValueError:
            raise ValueError(
                f"state mix {spec!r}: weight {value!r} of {name} is no number"
            ) from None
    return tuple(weights[k] for k in SAMPLED_KINDS)  # type: ignore[return-value]


def _free(geo, xy: tuple[float, float], cfg: DataConfig) -> bool:
    cell = geo.occupancy.to_cell(np.array(xy))[0]
    if not (0 <= cell[0] < geo.free.shape[0] and 0 <= cell[1] < geo.free.shape[1]):
        return False
    return bool(geo.free[cell[0], cell[1]] and geo.clearance[cell[0], cell[1]] >= cfg.min_clearance)


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def _perturb(rng: np.random.Generator, yaw: float, cfg: DataConfig) -> float:
    kind = rng.choice(3, p=np.asarray(cfg.heading_mix) / sum(cfg.heading_mix))
    if kind == 0:
        dyaw = rng.normal(0.0, math.radians(cfg.jitter_deg))
    elif kind == 1:
        dyaw = rng.uniform(-math.pi / 2, math.pi / 2)
    else:
        dyaw = rng.uniform(-math.pi, math.pi)
    return _wrap(yaw + dyaw)


def _offset(
    rng: np.random.Generator, route: np.ndarray, geo, cfg: DataConfig
) -> tuple[float, float, float] | None:
    x, y, yaw = route[int(rng.integers(len(route)))]
    off = float(np.clip(rng.normal(0.0, cfg.lateral_sigma), -cfg.lateral_max, cfg.lateral_max))
    px, py = x - off * math.sin(yaw), y + off * math.cos(yaw)
    return (px, py, yaw) if _free(geo, (px, py), cfg) else None


def sample_state(
    rng: np.random.Generator, route: np.ndarray, geo, cfg: DataConfig
) -> np.ndarray | None:
    """A robot pose near the route: lateral offset + heading perturbation, or None if not free."""
    at = _offset(rng, route, geo, cfg)
    if at is None:
        return None
    return np.array([at[0], at[1], _perturb(rng, at[2], cfg)])


class StateSampler:
    """Draws states of every kind around one teach route (candidate cells precomputed once)."""

    def __init__(self, scene, geo, route: np.ndarray, cfg: DataConfig) -> None:
        from scipy.spatial import cKDTree

        self.geo, self.route, self.cfg = geo, route, cfg
        tree = cKDTree(route[:, :2])
        xy = geo.xy_of(np.arange(len(geo.cells)))
        dist, nearest = tree.query(xy, distance_upper_bound=cfg.near_route_m)
        clear = geo.clearance[geo.cells[:, 0], geo.cells[:, 1]]
        ok = np.isfinite(dist) & (clear >= cfg.min_clearance)
        self.xy, self.nearest = xy, np.minimum(nearest, len(route) - 1)
        self.near_wall = np.nonzero(ok & (clear < cfg.near_wall_clearance))[0]
        in_door = np.zeros(len(xy), bool)
        for d in scene.doors:
            along, across = (0, 1) if d.axis == "x" else (1, 0)
            in_door |= (np.abs(xy[:, along] - d.center[along]) <= d.width / 2) & (
                np.abs(xy[:, across] - d.center[across]) <= cfg.doorway_depth
            )
        self.doorway = np.nonzero(ok & in_door)[0]

    def _near(self, rng: np.random.Generator, nodes: np.ndarray) -> np.ndarray | None:
        if nodes.size == 0:
            return None
        k = int(rng.choice(nodes))
        half = self.geo.resolution / 2  # anywhere in the cell, not on the grid's lattice
        px, py = self.xy[k] + rng.uniform(-half, half, 2)
        if not _free(self.geo, (px, py), self.cfg):
            return None
        return np.array([px, py, _perturb(rng, float(self.route[self.nearest[k], 2]), self.cfg)])

    def sample(self, rng: np.random.Generator, kind: str) -> np.ndarray | None:
        if kind == "route":
            return sample_state(rng, self.route, self.geo, self.cfg)
        if kind == "doorway":
            return self._near(rng, self.doorway)
        if kind == "near_wall":
            return self._near(rng, self.near_wall)
        if kind == "facing_away":
            at = _offset(rng, self.route, self.geo, self.cfg)
            if at is None:
                return None
            flip = math.pi + rng.normal(0.0, math.radians(self.cfg.reversal_sigma_deg))
            return np.array([at[0], at[1], _wrap(at[2] + flip)])
        raise ValueError(f"unknown state kind {kind!r}; choose one of {SAMPLED_KINDS}")


def build_route_map(sim, scene, ep, path: Path) -> Path:
    """The teach-run map of `ep`, built exactly as the evaluation builds it but culling the
    scene's own structure ids (version 2 walls and doors are objects)."""
    from services.planner.builder import build_map
    from services.sim.traversal import render_traversal
    from shared.mapfile import save_map

    trav = render_traversal(sim, ep.teach_route, look_at=ep.goal_xy, look_object=ep.goal_object)
    topo = build_map(trav, structure_ids=scene.structure_ids, source=f"episode {ep.episode_id}")
    save_map(topo, path)
    return path


def perception_config(scene, map_path: Path, cfg: DataConfig, **extra: object):
    """The GT perception settings for a scene of cfg's version (its structure ids, localiser)."""
    from services.perception.config import PerceptionConfig

    return PerceptionConfig(
        map_path=str(map_path),
        structure_ids=list(scene.structure_ids),
        localize=cfg.localizer,
        **extra,
    )


def scene_samples(seed: int, cfg: DataConfig) -> Samples:
    """All samples of one scene (deterministic in seed and cfg); tasks without episodes and
    routes the planner cannot plan on are skipped, and the scene fails only when none is usable."""
    from services.sim.episodes import EpisodeError, make_episodes
    from services.sim.geodesic import Geodesic
    from services.sim.scene import generate_scene
    from services.sim.traversal import unmapped_goal
    from services.sim.world import Simulator

    scene = generate_scene(seed, cfg.scene_version)
    geo = Geodesic(scene)
    sim = Simulator(scene)
    rng = np.random.default_rng([seed, 7])
    parts: list[Samples] = []
    skipped: list[str] = []
    try:
        with tempfile.TemporaryDirectory(prefix="ir-data-") as tmp:
            for task in cfg.tasks:
                try:
                    # from version 2 on, as the benchmark: a goal no teach frame images is
                    # redrawn (its routes would train on guidance without a plan)
                    refuse = unmapped_goal(sim) if cfg.scene_version >= 2 else None
                    episodes = make_episodes(
                        seed, task, cfg.routes_per_scene, geodesic=geo, refuse=refuse
                    )
                except EpisodeError as e:  # e.g. no 1.3x detour in a straight corridor
                    skipped.append(str(e))
                    continue
                for k, ep in enumerate(episodes):
                    map_path = Path(tmp) / f"{task}{k}{MAP_SUFFIX}"
                    rows = route_samples(sim, scene, geo, ep, map_path, rng, cfg, skipped)
                    if rows:
                        parts.append(pack_rows(rows, seed, task))
    finally:
        sim.close()
    if not parts:
        raise RuntimeError(f"scene {seed}: no usable route ({'; '.join(skipped)})")
    return concat(parts)


def route_samples(
    sim,
    scene,
    geo,
    ep,
    map_path: Path,
    rng: np.random.Generator,
    cfg: DataConfig,
    skipped: list[str],
) -> list:
    """(guidance, labels, pose, kind) rows of one teach route, through the real perception and
    planner logic on the map built exactly as the evaluation builds it."""
    from services.perception.logic import PerceptionLogic
    from services.planner.config import PlannerConfig
    from services.planner.logic import PlannerLogic
    from shared.messages import CameraFrame, Guidance

    build_route_map(sim, scene, ep, map_path)
    perception = PerceptionLogic(perception_config(scene, map_path, cfg))
    planner = PlannerLogic(PlannerConfig(map_path=str(map_path), goal_object=ep.goal_object))
    if planner.plan is None:
        skipped.append(f"{ep.episode_id}: {planner.last_error}")
        return []
    field_nodes = goal_field(geo, ep.goal_object)
    sampler = StateSampler(scene, geo, ep.teach_route, cfg)
    rows = []
    for kind, quota in zip(SAMPLED_KINDS, cfg.quota(), strict=True):
        got, tries = 0, 0
        while got < quota and tries < 5 * quota:
            tries += 1
            pose = sampler.sample(rng, kind)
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
            g = next(
                m for _, m in planner.guide(perception.objects(frame)) if isinstance(m, Guidance)
            )
            rows.append((g, expert_labels(geo, field_nodes, pose), pose, kind))
            got += 1
    return rows


def pack_rows(rows: list, seed: int, task: str, intents: list | None = None) -> Samples:
    """(guidance, labels, pose, kind) rows -> Samples. `intents`: the intent the controller
    actually used per row (on-policy data); default the guidance's own (zero when invalid)."""
    from services.sim.episodes import TASKS

    packed = [pack_with_ids(np.asarray(g.instances), g.instance_ids, g.distances) for g, *_ in rows]
    k = max([d.size for _, d, _ in packed] + [1])
    dist = np.full((len(rows), k), np.nan, np.float32)
    ids = np.full((len(rows), k), -1, np.int32)
    for i, (_, d, kept) in enumerate(packed):
        dist[i, : d.size], ids[i, : kept.size] = d, kept
    if intents is None:
        intents = [g.intent if g.intent_valid else (0.0, 0.0) for g, *_ in rows]
    return Samples(
        index=np.stack([ix for ix, _, _ in packed]),
        distances=dist,
        outlier=np.array([g.outlier for g, *_ in rows], np.float32),
        intent=np.array(intents, np.float32).reshape(len(rows), 2),
        intent_valid=np.array([g.intent_valid for g, *_ in rows], bool),
        remaining=np.array([g.remaining for g, *_ in rows], np.float32),
        waypoints=np.stack([r[1] for r in rows]),
        scene_seed=np.full(len(rows), seed, np.int32),
        pose=np.stack([r[2] for r in rows]),
        instance_ids=ids,
        kind=np.array([STATE_KINDS.index(r[3]) for r in rows], np.uint8),
        task=np.full(len(rows), TASKS.index(task), np.uint8),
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
    check_config(out, cfg)
    todo = [s for s in seeds if not (out / f"scene{s:05d}.npz").exists()]
    t0 = time.perf_counter()
    total, failed, per_scene = 0, {}, []
    jobs = [(s, cfg, str(out)) for s in todo]
    with tqdm(total=len(jobs), unit="scene") as bar:
        if workers <= 1:
            results = map(_safe_work, jobs)
            pool = None
        else:
            # spawn: a fresh interpreter per worker owns its own GL context (fork would share it)
            pool = mp.get_context("spawn").Pool(workers)
            results = pool.imap_unordered(_safe_work, jobs)
        try:
            for res in results:
                if isinstance(res, str):
                    seed, _, why = res.partition(":")
                    failed[int(seed)] = why
                else:
                    total += res[1]
                    per_scene.append(res[2])
                    bar.set_postfix(samples=total)
                bar.update()
        finally:
            if pool is not None:
                pool.close()
                pool.join()
    return {
        "scenes": len(todo) - len(failed),
        "samples": total,
        "seconds": time.perf_counter() - t0,
        # one worker's time per scene (wall time of the run ~ this * scenes / workers)
        "seconds_per_scene": float(np.mean(per_scene)) if per_scene else 0.0,
        "scene_version": cfg.scene_version,
        "failed": failed,
    }


def _safe_work(args: tuple[int, DataConfig, str]) -> tuple[int, int, float] | str:
    try:
        return _work(args)
    except Exception as exc:  # one bad scene must not lose the whole run: report it by seed
        return f"{args[0]}:{type(exc).__name__}: {exc}"


def _config_json(cfg: DataConfig) -> dict:
    return json.loads(json.dumps(asdict(cfg)))  # tuples -> lists, as read back from the file


def check_config(out: Path, cfg: DataConfig) -> None:
    """Record cfg next to the shards; refuse to resume a directory made with another config
    (a resumed run would silently mix, e.g., version 1 and version 2 scenes)."""
    path = out / CONFIG_FILE
    if path.is_file():
        old = json.loads(path.read_text())
        if old != _config_json(cfg):
            diff = {k: (old.get(k), v) for k, v in _config_json(cfg).items() if old.get(k) != v}
            raise ValueError(
                f"{out} holds shards of another data config (field: (theirs, yours)) {diff}; "
                "write to another --out"
            )
    elif any(out.glob("scene*.npz")):
        return  # shards from before configs were recorded: the version 1 default made them
    else:
        path.write_text(json.dumps(_config_json(cfg), indent=1))
