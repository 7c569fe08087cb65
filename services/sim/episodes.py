"""Benchmark episodes per scene and task, from the geodesic expert only.

Tasks: imitate (follow the mapped route), alt_goal (a goal seen but not visited while mapping),
shortcut (the mapped route is a >= 1.3x detour), reverse (start at the route's end, goal near its
start), opposite (imitate with the start heading turned by 0/60/120/150/180 deg, random sign).
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import connected_components

from services.sim.geodesic import Geodesic, path_length
from services.sim.scene import generate_scene
from services.sim.shapes import Scene

TASKS = ("imitate", "alt_goal", "shortcut", "reverse", "opposite")
OPPOSITE_OFFSETS_DEG = (0.0, 60.0, 120.0, 150.0, 180.0)
MIN_START_GOAL = 5.0  # metres geodesic
SHORTCUT_RATIO = 1.3
START_CLEARANCE = 0.3  # metres from any obstacle
SEEN_RANGE = 4.0  # metres: an object this close to the route with a clear line of sight was seen
ROUTE_STEP = 0.1  # metres between teach-route poses


class EpisodeError(RuntimeError):
    pass


@dataclass(frozen=True)
class Episode:
    scene_seed: int
    task: str
    index: int
    start_pose: np.ndarray  # (3,) x, y, yaw
    goal_object: int
    goal_xy: tuple[float, float]  # the goal object's centre
    teach_route: np.ndarray  # (M, 3) poses of the mapping run
    shortest_path_length: float  # l: geodesic metres from start to the goal region
    heading_offset_deg: float = 0.0

    @property
    def episode_id(self) -> str:
        return f"{self.scene_seed}-{self.task}-{self.index}"


def route_poses(xy: np.ndarray, step: float = ROUTE_STEP) -> np.ndarray:
    """Resample a polyline every `step` metres; yaw = direction of travel. (M, 3)."""
    seg = np.hypot(*np.diff(xy, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    at = np.append(np.arange(0.0, s[-1], step), s[-1])
    x, y = np.interp(at, s, xy[:, 0]), np.interp(at, s, xy[:, 1])
    # heading looks 0.3 m ahead so grid staircase steps do not jitter it
    ahead = np.minimum(at + 0.3, s[-1])
    yaw = np.arctan2(np.interp(ahead, s, xy[:, 1]) - y, np.interp(ahead, s, xy[:, 0]) - x)
    yaw[-1] = yaw[-2] if len(yaw) > 1 else 0.0
    return np.stack([x, y, yaw], axis=1)


def _line_of_sight(geo: Geodesic, a: np.ndarray, b: np.ndarray, object_id: int) -> bool:
    """No wall or other object between a and the object centre b (its own cells do not block)."""
    n = max(2, int(np.hypot(*(b - a)) / (geo.resolution / 2)))
    pts = a + (b - a) * np.linspace(0.0, 1.0, n)[:, None]
    cells = geo.occupancy.to_cell(pts)
    blocked = geo.occupancy.occupied[cells[:, 0], cells[:, 1]]
    fp = geo.scene.object_by_id(object_id).footprint()
    own = np.array([fp.distance_to(*p) < geo.resolution * 2 for p in pts])
    return not bool(np.any(blocked & ~own))


class _Sampler:
    def __init__(self, scene: Scene, geo: Geodesic, rng: np.random.Generator):
        self.scene, self.geo, self.rng = scene, geo, rng
        _, labels = connected_components(geo.graph, directed=False)
        main = labels == np.argmax(np.bincount(labels))  # islands behind furniture are not starts
        ok = (geo.clearance[geo.free] >= START_CLEARANCE) & main
        self.start_nodes = np.nonzero(ok)[0]
        self.reasons: Counter[str] = Counter()
        self.object_ids = [o.id for o in scene.objects]

    def start(self) -> np.ndarray:
        return self.geo.xy_of([int(self.rng.choice(self.start_nodes))])[0]

    def far_object(self, a: np.ndarray, exclude: tuple[int, ...] = ()) -> int | None:
        """A random object >= MIN_START_GOAL geodesic from a (None, counting why, if none)."""
        ids = [i for i in self.object_ids if i not in exclude]
        far = [i for i in ids if MIN_START_GOAL <= self.geo.distance_to_object(a, i) < np.inf]
        if not far:
            self.reasons["no object >= 5 m geodesic from the sampled start"] += 1
            return None
        return int(self.rng.choice(far))

    def route(self, a: np.ndarray, object_id: int) -> np.ndarray:
        return self.geo.path_to_object(a, object_id)


def _episode(
    scene: Scene,
    task: str,
    index: int,
    start_xy: np.ndarray,
    yaw: float,
    goal: int,
    route_xy: np.ndarray,
    ell: float,
    offset: float = 0.0,
) -> Episode:
    obj = scene.object_by_id(goal)
    return Episode(
        scene.seed,
        task,
        index,
        np.array([start_xy[0], start_xy[1], yaw]),
        goal,
        obj.position,
        route_poses(route_xy),
        ell,
        offset,
    )


def _try(task: str, s: _Sampler, index: int) -> Episode | None:
    geo, scene = s.geo, s.scene
    a = s.start()
    goal = s.far_object(a)
    if goal is None:
        return None
    route = s.route(a, goal)
    ell = geo.distance_to_object(a, goal)
    poses = route_poses(route)
    if task == "imitate":
        return _episode(scene, task, index, a, float(poses[0, 2]), goal, route, ell)
    if task == "opposite":
        offset = OPPOSITE_OFFSETS_DEG[index % len(OPPOSITE_OFFSETS_DEG)] * (
            1 if s.rng.random() < 0.5 else -1
        )
        yaw = math.atan2(
            math.sin(poses[0, 2] + math.radians(offset)),
            math.cos(poses[0, 2] + math.radians(offset)),
        )
        return _episode(scene, task, index, a, yaw, goal, route, ell, offset)
    if task == "shortcut":
        w = s.start()
        detour = np.concatenate([geo.path(a, w), geo.path_to_object(w, goal)[1:]])
        if (
            path_length(detour) < SHORTCUT_RATIO * path_length(route)
            or geo.distance_to_object(w, goal) == 0.0
        ):
            s.reasons["detour via the sampled waypoint shorter than 1.3x the shortest route"] += 1
            return None
        return _episode(
            scene,
            task,
            index,
            a,
            float(route_poses(geo.path_to_object(a, goal))[0, 2]),
            goal,
            detour,
            ell,
        )
    if task == "reverse":
        end = route[-1]
        near_start = [
            i
            for i in s.object_ids
            if geo.distance_to_object(a, i) == 0.0
            and geo.distance_to_object(end, i) >= MIN_START_GOAL
        ]
        if not near_start:
            s.reasons["no object within 1 m of the route start that is >= 5 m from its end"] += 1
            return None
        back = int(s.rng.choice(near_start))
        ell_back = geo.distance_to_object(end, back)
        yaw = float(route_poses(geo.path_to_object(end, back))[0, 2])
        return _episode(scene, task, index, end, yaw, back, route, ell_back)
    if task == "alt_goal":
        visited = [
            i
            for i in s.object_ids
            if min(geo.distance_to_object(p, i) for p in poses[:, :2]) == 0.0
        ]
        seen = []
        for i in s.object_ids:
            if i in visited or not MIN_START_GOAL <= geo.distance_to_object(a, i) < np.inf:
                continue
            c = np.array(scene.object_by_id(i).position)
            near = poses[np.hypot(*(poses[:, :2] - c).T) <= SEEN_RANGE]
            if any(_line_of_sight(geo, p[:2], c, i) for p in near[:: max(1, len(near) // 6)]):
                seen.append(i)
        if not seen:
            s.reasons[
                "no object seen from the teach route but never within 1 m of it, >= 5 m from the start"
            ] += 1
            return None
        alt = int(s.rng.choice(seen))
        yaw = float(route_poses(geo.path_to_object(a, alt))[0, 2])
        return _episode(scene, task, index, a, yaw, alt, route, geo.distance_to_object(a, alt))
    raise ValueError(f"unknown task {task!r}; choose one of {TASKS}")


def make_episodes(
    seed: int,
    task: str,
    n: int,
    geodesic: Geodesic | None = None,
    max_tries: int = 60,
    refuse: Callable[[Episode], str | None] | None = None,
) -> list[Episode]:
    """n reproducible episodes of `task` in scene `seed`, each with a goal of its own (as the
    paper's 3 episodes per scene; Opposite indexes its offsets and may repeat a goal);
    EpisodeError says why when it cannot. Episode i never depends on n. `refuse` (optional)
    returns why a drawn episode is unusable (e.g. its goal would not be in the map), or None;
    a refused episode is redrawn."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; choose one of {TASKS}")
    scene = geodesic.scene if geodesic is not None else generate_scene(seed)
    geo = geodesic or Geodesic(scene)
    rng = np.random.default_rng([seed, TASKS.index(task)])
    sampler = _Sampler(scene, geo, rng)
    episodes: list[Episode] = []
    tries = 0
    while len(episodes) < n and tries < max_tries * n:
        tries += 1
        ep = _try(task, sampler, len(episodes))
        if ep is None:
            continue
        if task != "opposite" and ep.goal_object in {e.goal_object for e in episodes}:
            sampler.reasons["goal already taken by an earlier episode of this task"] += 1
            continue
        why = refuse(ep) if refuse is not None else None
        if why:
            sampler.reasons[why] += 1
            continue
        episodes.append(ep)
    if len(episodes) < n:
        why = "; ".join(f"{k} ({v}x)" for k, v in sampler.reasons.most_common())
        raise EpisodeError(
            f"scene {seed} task {task}: only {len(episodes)}/{n} episodes after {tries} tries: {why}"
        )
    return episodes


def opposite_episode(ep: Episode, heading_offset_deg: float) -> Episode:
    """The paper's Opposite variant: `ep` with its start heading turned by the offset
    (degrees, signed); the route, goal and shortest path stay those of `ep`."""
    return dataclasses.replace(
        ep,
        task="opposite",
        start_pose=turned_start(ep, heading_offset_deg),
        heading_offset_deg=float(heading_offset_deg),
    )


def turned_start(ep: Episode, degrees: float) -> np.ndarray:
    """`ep`'s start pose with its heading turned by `degrees` (signed), wrapped to +-pi."""
    pose = np.array(ep.start_pose, dtype=np.float64)
    pose[2] = math.remainder(pose[2] + math.radians(degrees), 2 * math.pi)
    return pose
