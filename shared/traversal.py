"""Traversal file: the frames of a teach run (sim or real robot) that the map builder reads.

Format (docs/architecture.md): version, rgb, depth, instances, poses, intrinsics,
camera_height, scene_seed (optional: categories, scene_version), as one `.npz`. Loaded with allow_pickle=False; any problem raises
TraversalError naming the file.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shared.conventions import TRAVERSAL_SUFFIX

FORMAT_VERSION = 1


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
    # instance id -> category name, when the source knows it (the simulator does; a real
    # camera without a classifier does not); optional in the file, {} when absent
    categories: dict[int, str] = field(default_factory=dict)
    # the simulator's scene generator version (1, 2); 0: not a simulator scene, or a file
    # written before traversals recorded it
    scene_version: int = 0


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
            categories=np.array(json.dumps({str(k): v for k, v in trav.categories.items()})),
            scene_version=np.int64(trav.scene_version),
        )
    except OSError as e:
        raise TraversalError(f"cannot write traversal {path}: {e}") from e
    return (
        path
        if path.suffix == TRAVERSAL_SUFFIX
        else path.with_suffix(path.suffix + TRAVERSAL_SUFFIX)
    )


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
        _categories(data.get("categories"), path),
        int(data["scene_version"]) if "scene_version" in data else 0,
    )


def _categories(raw: np.ndarray | None, path: Path) -> dict[int, str]:
    if raw is None:
        return {}
    try:
        return {int(k): str(v) for k, v in json.loads(str(raw)).items()}
    except (ValueError, AttributeError) as e:
        raise TraversalError(f"traversal {path}: categories are not an id -> name map ({e})") from e
