"""Teach runs: frames rendered along a route at the mapping camera height, saved as `.npz`.

Format (docs/architecture.md): version, rgb, depth, instances, poses, intrinsics,
camera_height, scene_seed. Loaded with allow_pickle=False; any problem raises TraversalError.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

FORMAT_VERSION = 1
FRAME_SPACING = 0.4  # metres between teach-run frames


class TraversalError(RuntimeError):
    pass


@dataclass(frozen=True)
class Traversal:
    rgb: np.ndarray  # (T, H, W, 3) uint8
    depth: np.ndarray  # (T, H, W) float32
    instances: np.ndarray  # (T, H, W) int32
    poses: np.ndarray  # (T, 3) float64
    intrinsics: np.ndarray  # (4,) float64
    camera_height: float
    scene_seed: int
    version: int = FORMAT_VERSION


def frame_poses(route: np.ndarray, spacing: float = FRAME_SPACING) -> np.ndarray:
    """Route poses (M, 3) thinned to about one every `spacing` metres, last pose kept."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(route[:, :2], axis=0).T))])
    keep = np.searchsorted(s, np.arange(0.0, s[-1], spacing))
    keep = np.unique(np.append(keep, len(route) - 1))
    return route[keep]


GLANCE_MIN_PIXELS = 50  # the goal counts as imaged when it covers this many pixels
GLANCE_CANDIDATES = 12  # route poses tried, nearest to the goal first


def render_traversal(
    sim: object,
    route: np.ndarray,
    spacing: float = FRAME_SPACING,
    camera_height: float | None = None,
    look_at: tuple[float, float] | None = None,
    look_object: int | None = None,
) -> Traversal:
    """Render `route` with a services.sim.world.Simulator at the mapping camera height.

    With `look_at`/`look_object` (the episode's goal), the teach run also glances at the goal
    from the nearest route pose that can see it, as a mapping operator would: the goal must
    be in the map for the planner to plan to it (Reverse goals lie behind the first frame,
    Alt Goal objects beside the route)."""
    h = sim.cfg.map_camera_height if camera_height is None else camera_height
    poses = frame_poses(route, spacing)
    obs = [sim.render(pose=p, camera_height=h) for p in poses]
    if look_at is not None and look_object is not None:
        seen = max(int((o.instances == look_object).sum()) for o in obs)
        if seen < GLANCE_MIN_PIXELS:
            gx, gy = look_at
            order = np.argsort(np.hypot(poses[:, 0] - gx, poses[:, 1] - gy))
            for i in order[:GLANCE_CANDIDATES]:
                x, y = poses[i, :2]
                glance = sim.render(
                    pose=np.array([x, y, np.arctan2(gy - y, gx - x)]), camera_height=h
                )
                if int((glance.instances == look_object).sum()) >= GLANCE_MIN_PIXELS:
                    obs.insert(int(i) + 1, glance)
                    break
    return Traversal(
        rgb=np.stack([o.rgb for o in obs]),
        depth=np.stack([o.depth for o in obs]),
        instances=np.stack([o.instances for o in obs]),
        poses=np.stack([o.pose for o in obs]).astype(np.float64),
        intrinsics=np.asarray(sim.cfg.intrinsics, dtype=np.float64),
        camera_height=float(h),
        scene_seed=int(sim.scene.seed),
    )


_DTYPES = {
    "rgb": np.uint8,
    "depth": np.float32,
    "instances": np.int32,
    "poses": np.float64,
    "intrinsics": np.float64,
}


def save_traversal(path: str | Path, trav: Traversal) -> Path:
    path = Path(path)
    try:
        np.savez_compressed(
            path,
            version=np.int64(trav.version),
            rgb=trav.rgb,
            depth=trav.depth,
            instances=trav.instances,
            poses=trav.poses,
            intrinsics=trav.intrinsics,
            camera_height=np.float64(trav.camera_height),
            scene_seed=np.int64(trav.scene_seed),
        )
    except OSError as e:
        raise TraversalError(f"cannot write traversal {path}: {e}") from e
    return path if path.suffix == ".npz" else path.with_suffix(path.suffix + ".npz")


def load_traversal(path: str | Path) -> Traversal:
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError) as e:
        raise TraversalError(f"cannot read traversal {path}: {e}") from e
    missing = {"version", "camera_height", "scene_seed", *_DTYPES} - set(data)
    if missing:
        raise TraversalError(
            f"traversal {path} lacks keys {sorted(missing)}; re-record it with `intentreact sim`"
        )
    if int(data["version"]) != FORMAT_VERSION:
        raise TraversalError(
            f"traversal {path} has version {int(data['version'])}, this code reads {FORMAT_VERSION}"
        )
    for k, dt in _DTYPES.items():
        if data[k].dtype != dt:
            raise TraversalError(
                f"traversal {path}: {k} has dtype {data[k].dtype}, expected {np.dtype(dt)}"
            )
    t = len(data["poses"])
    if data["poses"].shape != (t, 3) or data["intrinsics"].shape != (4,) or t == 0:
        raise TraversalError(
            f"traversal {path}: poses {data['poses'].shape} / intrinsics {data['intrinsics'].shape} malformed"
        )
    if (
        data["rgb"].shape[:1] != (t,)
        or data["depth"].shape != data["rgb"].shape[:3]
        or data["instances"].shape != data["depth"].shape
    ):
        raise TraversalError(
            f"traversal {path}: frame arrays disagree: rgb {data['rgb'].shape} depth {data['depth'].shape} instances {data['instances'].shape} poses {t}"
        )
    return Traversal(
        data["rgb"],
        data["depth"],
        data["instances"],
        data["poses"],
        data["intrinsics"],
        float(data["camera_height"]),
        int(data["scene_seed"]),
        int(data["version"]),
    )
