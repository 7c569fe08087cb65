"""Training-sample shards (.npz, no pickle) and their batched costmap assembly.

A sample stores its costmap compactly: an index image (60, 80) uint8 where 0 is uncovered and
i >= 1 is the i-th listed instance, plus that instance's topological distance (NaN padded).
The 8-channel costmap is rebuilt on the fly by a gather from per-sample encoding tables, which
gives exactly `costmap.build_costmap` for an id image.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import torch

from services.controller import costmap as cm

# 2: + instance_ids, kind, task (inspection: which ids the costmap shows, how a state was made)
SHARD_VERSION = 2
READABLE_VERSIONS = (1, 2)  # version 1 shards read with ids unknown (-1), kind "route", task 0
MAX_INSTANCES = 64  # per image; more are dropped farthest-first when a sample is packed
# how a state was made (Samples.kind indexes this); the first four are sampled by training.data,
# "on_policy" states are those a controller visited in closed loop (training.dagger)
STATE_KINDS = ("route", "doorway", "near_wall", "facing_away", "on_policy")


@dataclass
class Samples:
    """A batch of samples; every field has the sample axis first."""

    index: np.ndarray  # uint8 (N, 60, 80): 0 uncovered, i = instance i-1 of `distances`
    distances: np.ndarray  # float32 (N, K): topological metres, NaN = padding
    outlier: np.ndarray  # float32 (N,): the outlier value of that sample's guidance
    intent: np.ndarray  # float32 (N, 2): (cos, sin) robot frame
    intent_valid: np.ndarray  # bool (N,)
    remaining: np.ndarray  # float32 (N,): planner's remaining topological distance, metres
    waypoints: np.ndarray  # float32 (N, 10, 4): x, y, cos, sin robot frame
    scene_seed: np.ndarray  # int32 (N,)
    pose: np.ndarray  # float64 (N, 3): world pose of the state (for inspection)
    # inspection only (the network never sees them); None = unknown, filled in __post_init__
    instance_ids: np.ndarray | None = field(default=None)  # int32 (N, K): id per distance, -1 pad
    kind: np.ndarray | None = field(default=None)  # uint8 (N,): index into STATE_KINDS
    task: np.ndarray | None = field(default=None)  # uint8 (N,): services.sim.episodes.TASKS index

    def __post_init__(self) -> None:
        n = len(self)
        if self.instance_ids is None:
            self.instance_ids = np.full(self.distances.shape, -1, np.int32)
        if self.kind is None:
            self.kind = np.zeros(n, np.uint8)
        if self.task is None:
            self.task = np.zeros(n, np.uint8)

    def __len__(self) -> int:
        return int(self.index.shape[0])

    def take(self, sel: np.ndarray) -> Samples:
        return Samples(**{f.name: getattr(self, f.name)[sel] for f in fields(self)})


def pack_sample(
    instances: np.ndarray, instance_ids: list[int], distances: list[float]
) -> tuple[np.ndarray, np.ndarray]:
    """Id image (60, 80) + per-instance distances -> (index uint8 (60, 80), distances float32 (K,))."""
    index, dist, _ = pack_with_ids(instances, instance_ids, distances)
    return index, dist


def pack_with_ids(
    instances: np.ndarray, instance_ids: list[int], distances: list[float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`pack_sample` plus the ids it kept, int32 (K,), in the order of the distances."""
    ids = np.asarray(instance_ids, dtype=np.int64)
    dist = np.asarray(distances, dtype=np.float32)
    if ids.size > MAX_INSTANCES:
        keep = np.argsort(dist, kind="stable")[:MAX_INSTANCES]
        ids, dist = ids[keep], dist[keep]
    index = np.zeros(instances.shape, dtype=np.uint8)
    for i, k in enumerate(ids, start=1):  # K <= 64 compares of a 4800-pixel image: fine offline
        index[instances == k] = i
    return index, dist, ids.astype(np.int32)


def concat(parts: list[Samples]) -> Samples:
    k = max(p.distances.shape[1] for p in parts)

    def pad(name: str, value: float) -> np.ndarray:
        return np.concatenate(
            [
                np.pad(
                    getattr(p, name), ((0, 0), (0, k - p.distances.shape[1])), constant_values=value
                )
                for p in parts
            ]
        )

    out = {
        f.name: np.concatenate([getattr(p, f.name) for p in parts])
        for f in fields(Samples)
        if f.name not in ("distances", "instance_ids")
    }
    return Samples(distances=pad("distances", np.nan), instance_ids=pad("instance_ids", -1), **out)


def save_shard(path: str | Path, s: Samples) -> None:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with open(p, "wb") as fh:  # a file object stops numpy from appending ".npz"
        np.savez_compressed(
            fh, version=np.int32(SHARD_VERSION), **{f.name: getattr(s, f.name) for f in fields(s)}
        )


def load_shard(path: str | Path) -> Samples:
    p = Path(path)
    try:
        with np.load(p, allow_pickle=False) as z:
            if int(z["version"]) not in READABLE_VERSIONS:
                raise ValueError(
                    f"version {int(z['version'])}, expected one of {READABLE_VERSIONS}"
                )
            return Samples(**{f.name: z[f.name] for f in fields(Samples) if f.name in z.files})
    except (OSError, KeyError, ValueError) as exc:
        raise ValueError(
            f"shard {p} is unreadable ({exc}); regenerate it with `intentreact train data`"
        ) from exc


def load_dir(directory: str | Path, pattern: str = "*.npz") -> Samples:
    """Every shard of `directory` matching `pattern` (round-0 shards are scene*.npz, on-policy
    shards of DAgger round r are dagger{r}-scene*.npz)."""
    d = Path(directory)
    shards = sorted(d.glob(pattern))
    if not shards:
        raise FileNotFoundError(
            f"no {pattern} shards in {d}: run `intentreact train data -o {d}` first"
        )
    return concat([load_shard(s) for s in shards])


def encoding_tables(distances: np.ndarray, outlier: np.ndarray) -> np.ndarray:
    """(N, K) distances -> (N, K+1, 8) float32 tables; row 0 is the uncovered zero encoding."""
    n, k = distances.shape
    table = np.zeros((n, k + 1, cm.N_CHANNELS), dtype=np.float32)
    for i in range(n):  # once per dataset load, not per batch
        valid = ~np.isnan(distances[i])
        table[i, 1 : 1 + valid.sum()] = cm.encode(
            cm.normalise_distances(distances[i][valid], float(outlier[i]))
        )
    return table


class TensorData:
    """Samples as torch tensors with a batched costmap gather; everything stays in memory."""

    def __init__(self, s: Samples) -> None:
        self.index = torch.from_numpy(
            np.ascontiguousarray(s.index.reshape(len(s), -1))
        )  # (N, H*W) uint8
        self.table = torch.from_numpy(encoding_tables(s.distances, s.outlier))  # (N, K+1, 8)
        self.intent = torch.from_numpy(s.intent.astype(np.float32))
        self.remaining = torch.from_numpy(s.remaining.astype(np.float32))
        self.waypoints = torch.from_numpy(s.waypoints.astype(np.float32))
        self.shape = s.index.shape[1:]

    def __len__(self) -> int:
        return int(self.index.shape[0])

    def batch(self, ix: torch.Tensor) -> tuple[torch.Tensor, ...]:
        idx = self.index[ix].long()  # (B, H*W)
        table = self.table[ix]  # (B, K+1, 8)
        pix = torch.gather(table, 1, idx[:, :, None].expand(-1, -1, table.shape[2]))  # (B, H*W, 8)
        costmap = pix.transpose(1, 2).reshape(len(ix), table.shape[2], *self.shape)  # (B, 8, H, W)
        return costmap, self.intent[ix], self.remaining[ix], self.waypoints[ix]
