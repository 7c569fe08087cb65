"""Teach runs in the simulator: frames rendered along a route at the mapping camera height
(the file format is shared.traversal)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np

from shared.conventions import MIN_MASK_PIXELS
from shared.traversal import Traversal

FRAME_SPACING = 0.4  # metres between teach-run frames


def frame_poses(route: np.ndarray, spacing: float = FRAME_SPACING) -> np.ndarray:
    """Route poses (M, 3) thinned to about one every `spacing` metres, last pose kept."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(route[:, :2], axis=0).T))])
    keep = np.searchsorted(s, np.arange(0.0, s[-1], spacing))
    keep = np.unique(np.append(keep, len(route) - 1))
    return route[keep]


GLANCE_MIN_PIXELS = 50  # the goal counts as imaged when it covers this many pixels
GLANCE_CANDIDATES = 12  # route poses tried, nearest to the goal first
assert MIN_MASK_PIXELS < GLANCE_MIN_PIXELS, "unmapped_goal relies on it"


def render_traversal(
    sim: object,
    route: np.ndarray,
    spacing: float = FRAME_SPACING,
    camera_height: float | None = None,
    look_at: tuple[float, float] | None = None,
    look_object: int | None = None,
    back_views: bool = False,
) -> Traversal:
    """Render `route` with a services.sim.world.Simulator at the mapping camera height.

    With `look_at`/`look_object` (the episode's goal), the teach run also glances at the goal
    from the nearest route pose that can see it, as a mapping operator would: the goal must
    be in the map for the planner to plan to it (Reverse goals lie behind the first frame,
    Alt Goal objects beside the route). `back_views`: each frame is followed by one from the
    same place facing the other way (a rear camera on the teach run)."""
    h = sim.cfg.map_camera_height if camera_height is None else camera_height
    poses = frame_poses(route, spacing)
    if back_views:
        back = poses + np.array([0.0, 0.0, np.pi])
        back[:, 2] = np.arctan2(np.sin(back[:, 2]), np.cos(back[:, 2]))
        poses = np.stack([poses, back], axis=1).reshape(-1, 3)
    obs = [sim.render(pose=p, camera_height=h) for p in poses]
    if look_at is not None and look_object is not None:
        seen = max(int((o.instances == look_object).sum()) for o in obs)
        if seen < GLANCE_MIN_PIXELS:
            for i, pose in glances(poses, look_at):
                glance = sim.render(pose=pose, camera_height=h)
                if int((glance.instances == look_object).sum()) >= GLANCE_MIN_PIXELS:
                    obs.insert(i + 1, glance)
                    break
    return Traversal(
        rgb=np.stack([o.rgb for o in obs]),
        depth=np.stack([o.depth for o in obs]),
        instances=np.stack([o.instances for o in obs]),
        poses=np.stack([o.pose for o in obs]).astype(np.float64),
        intrinsics=np.asarray(sim.cfg.intrinsics, dtype=np.float64),
        camera_height=float(h),
        scene_seed=int(sim.scene.seed),
        categories=dict(sim.scene.categories),
        scene_version=int(sim.scene.version),
    )


def nearest_first(poses: np.ndarray, xy: tuple[float, float]) -> np.ndarray:
    """Indices of `poses` (M, 3) by their distance to the point `xy`, nearest first."""
    return np.argsort(np.hypot(poses[:, 0] - xy[0], poses[:, 1] - xy[1]))


def glances(poses: np.ndarray, goal_xy: tuple[float, float]) -> Iterator[tuple[int, np.ndarray]]:
    """(route index, pose) of the glances a teach run tries at its goal: from the
    GLANCE_CANDIDATES route poses nearest the goal, nearest first, facing the goal."""
    gx, gy = goal_xy
    for i in nearest_first(poses, goal_xy)[:GLANCE_CANDIDATES]:
        x, y = poses[i, :2]
        yield int(i), np.array([x, y, np.arctan2(gy - y, gx - x)])


def unmapped_goal(sim: object) -> Callable[[object], str | None]:
    """For make_episodes(refuse=...): why an episode's goal would not be in its teach-run map
    (no teach frame, glance included, images it with MIN_MASK_PIXELS), else None. Such an
    episode no method can solve: the planner has no node to plan to.

    The same answer as rendering the teach run with `render_traversal` and counting the goal's
    pixels, at a fraction of the cost: ids only (no colour pass; the ids are the same bit for
    bit), frames nearest the goal first, and it stops at the first frame that images the goal
    well enough. Only when none does, it tries the glances `render_traversal` would."""

    def goal_px(pose: np.ndarray, h: float, goal: int) -> int:
        return int((sim.render(pose=pose, camera_height=h, rgb=False).instances == goal).sum())

    def why(ep) -> str | None:
        h = sim.cfg.map_camera_height
        poses = frame_poses(ep.teach_route)
        order = nearest_first(poses, ep.goal_xy)
        if any(goal_px(poses[i], h, ep.goal_object) >= MIN_MASK_PIXELS for i in order):
            return None
        # No frame reaches MIN_MASK_PIXELS (< GLANCE_MIN_PIXELS), so render_traversal glances:
        # the first glance imaging the goal with GLANCE_MIN_PIXELS joins the run.
        if any(
            goal_px(pose, h, ep.goal_object) >= GLANCE_MIN_PIXELS
            for _, pose in glances(poses, ep.goal_xy)
        ):
            return None
        return f"goal imaged with < {MIN_MASK_PIXELS} px in every teach frame: not in the map"

    return why


@contextmanager
def first_imitate(seed: int, version: int = 2) -> Iterator[tuple[object, object, object]]:
    """(scene, simulator, first imitate episode) of scene `seed`; the simulator is closed on
    leaving the block."""
    from services.sim.episodes import make_episodes
    from services.sim.geodesic import Geodesic
    from services.sim.scene import generate_scene
    from services.sim.world import Simulator

    scene = generate_scene(seed, version)
    sim = Simulator(scene)
    try:
        yield scene, sim, make_episodes(seed, "imitate", 1, geodesic=Geodesic(scene))[0]
    finally:
        sim.close()


def offset_poses(
    poses: np.ndarray, rng: np.random.Generator, xy: float = 0.5, yaw_deg: float = 30.0
) -> np.ndarray:
    """(M, 3) poses moved up to `xy` metres in x and y and turned up to `yaw_deg`: a robot that
    does not retrace the teach run exactly."""
    return poses + np.column_stack(
        [
            rng.uniform(-xy, xy, (len(poses), 2)),
            np.radians(rng.uniform(-yaw_deg, yaw_deg, len(poses))),
        ]
    )


def imitate_teach_runs(
    seed: int, version: int = 2, camera_heights: tuple[float | None, ...] = (None,)
) -> tuple[object, list[Traversal]]:
    """Scene `seed` (generator `version`) and its first imitate episode's teach run rendered
    at each of `camera_heights` (None: the mapping camera's)."""
    with first_imitate(seed, version) as (scene, sim, ep):
        return scene, [
            render_traversal(sim, ep.teach_route, camera_height=h) for h in camera_heights
        ]
