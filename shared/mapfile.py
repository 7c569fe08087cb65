"""Map file: versioned msgpack, numpy arrays as {dtype, shape, bytes} (never pickle).

Layout: {"format": "intentreact-topomap", "version": 1, "meta": {...}, "arrays": {...}}.
Every problem raises MapError naming the file and what to do.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import msgpack
import numpy as np

from shared.topomap import MapError, PackedMasks, TopoMap

FORMAT = "intentreact-topomap"
VERSION = 1

_ARRAYS = (
    "node_image",
    "node_instance",
    "node_point",
    "node_center",
    "node_area",
    "edge_src",
    "edge_dst",
    "edge_weight",
    "image_poses",
)
_MASKS = ("bbox", "offsets", "bits")


def private_tmp(path: str | Path, suffix: str = ".tmp") -> Path:
    """A temporary name beside `path` that no other process writes (it carries this process's
    id), for write-then-rename: workers that build the same file at once each rename a whole
    file of their own, and the last rename wins."""
    p = Path(path)
    return p.with_name(f"{p.name}.{os.getpid()}{suffix}")


@contextmanager
def replacing(path: str | Path, suffix: str = ".tmp") -> Iterator[Path]:
    """Write-then-rename: the block writes the `private_tmp` name it is given, which then
    replaces `path` in one rename, so a reader never sees half a file. If the block raises,
    the temporary file is removed and `path` stays as it was."""
    tmp = private_tmp(path, suffix)
    try:
        yield tmp
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    tmp.replace(path)


def _enc(a: np.ndarray) -> dict[str, Any]:
    a = np.ascontiguousarray(a)
    return {"dtype": a.dtype.str, "shape": list(a.shape), "data": a.tobytes()}


def _dec(obj: Any, name: str, path: Path) -> np.ndarray:
    try:
        a = np.frombuffer(obj["data"], dtype=np.dtype(obj["dtype"]))
        return a.reshape(obj["shape"]).copy()
    except (KeyError, TypeError, ValueError) as exc:
        raise MapError(
            f"map file {path}: array {name!r} is malformed ({exc}); rebuild the map"
        ) from exc


def save_map(topo: TopoMap, path: str | Path) -> Path:
    """Write `topo` to `path` (parent folders created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {k: _enc(getattr(topo, k)) for k in _ARRAYS}
    arrays.update({f"mask_{k}": _enc(getattr(topo.masks, k)) for k in _MASKS})
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "meta": {
            "image_shape": list(topo.image_shape),
            "intrinsics": list(topo.intrinsics),
            "camera_height": topo.camera_height,
            "scene_seed": topo.scene_seed,
            "builder_version": topo.builder_version,
            "source": topo.source,
            "categories": {str(k): v for k, v in topo.categories.items()},
            "scene_version": topo.scene_version,
        },
        "arrays": arrays,
    }
    path.write_bytes(msgpack.packb(doc, use_bin_type=True))
    return path


def load_map(path: str | Path) -> TopoMap:
    """Read a map file; MapError (naming the file) when missing, corrupt or another version."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise MapError(f"map file {path}: cannot read ({exc.strerror}); check the path") from exc
    try:
        doc = msgpack.unpackb(raw, raw=False)
    except (msgpack.ExtraData, msgpack.FormatError, msgpack.StackError, ValueError) as exc:
        raise MapError(
            f"map file {path}: not a valid msgpack map file ({exc}); rebuild it with `intentreact map build`"
        ) from exc
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise MapError(
            f"map file {path}: not an IntentReact map (format {doc.get('format') if isinstance(doc, dict) else None!r})"
        )
    if doc.get("version") != VERSION:
        raise MapError(
            f"map file {path}: version {doc.get('version')!r}, this build reads version {VERSION}; "
            "rebuild the map with `intentreact map build`"
        )
    try:
        meta, arrays = doc["meta"], doc["arrays"]
        a = {k: _dec(arrays[k], k, path) for k in _ARRAYS}
        masks = PackedMasks(*(_dec(arrays[f"mask_{k}"], f"mask_{k}", path) for k in _MASKS))
        topo = TopoMap(
            **a,
            masks=masks,
            image_shape=(int(meta["image_shape"][0]), int(meta["image_shape"][1])),
            intrinsics=tuple(float(v) for v in meta["intrinsics"]),  # type: ignore[arg-type]
            camera_height=float(meta["camera_height"]),
            scene_seed=int(meta["scene_seed"]),
            builder_version=str(meta["builder_version"]),
            source=str(path),
            categories={int(k): str(v) for k, v in meta.get("categories", {}).items()},
            scene_version=int(meta.get("scene_version", 0)),
        )
    except (KeyError, TypeError, IndexError) as exc:
        raise MapError(f"map file {path}: missing field {exc}; rebuild the map") from exc
    topo.check()
    return topo
