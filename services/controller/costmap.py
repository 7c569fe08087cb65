"""Object-centric costmap: per-instance topological distances painted through instance masks.

Distances are min-max normalised per image, encoded with a fixed 8-channel sine/cosine
encoding and summed over the masks covering each pixel. Outliers
(unmatched or unreachable instances) get the encoding of a fixed value outside [0, 1].
"""

from __future__ import annotations

import numpy as np

from shared.topoplan import OUTLIER_NORM, normalise_distances  # noqa: F401 (re-exported)

N_CHANNELS = 8
# Angular frequencies (pi/2) * 2^i: the first pair sweeps a quarter period over [0, 1],
# so the encoding is injective on valid distances; the higher ones add resolution.
FREQUENCIES = (np.pi / 2.0) * 2.0 ** np.arange(N_CHANNELS // 2)


def encode(normalised: np.ndarray) -> np.ndarray:
    """Fixed sine/cosine encoding: (K,) -> (K, 8) as [sin w0 p, cos w0 p, sin w1 p, ...]."""
    p = np.asarray(normalised, dtype=np.float64).reshape(-1, 1) * FREQUENCIES[None, :]  # (K, 4)
    enc = np.empty((p.shape[0], N_CHANNELS), dtype=np.float64)
    enc[:, 0::2] = np.sin(p)
    enc[:, 1::2] = np.cos(p)
    return enc


def paint(masks: np.ndarray, encodings: np.ndarray) -> np.ndarray:
    """Sum the encodings of the masks covering each pixel: (K, H, W) bool x (K, 8) -> (8, H, W)."""
    k, h, w = masks.shape
    assert encodings.shape == (k, N_CHANNELS), (encodings.shape, k)
    flat = masks.reshape(k, h * w).T.astype(np.float32)  # (H*W, K)
    return np.ascontiguousarray((flat @ encodings.astype(np.float32)).T.reshape(N_CHANNELS, h, w))


def masks_from_ids(instances: np.ndarray, instance_ids: np.ndarray) -> np.ndarray:
    """One boolean mask per listed id from an instance-id image: (H, W) -> (K, H, W)."""
    ids = np.asarray(instance_ids, dtype=np.int64).reshape(-1, 1, 1)
    return instances[None, :, :] == ids


def build_costmap(
    instances: np.ndarray | None,
    instance_ids: list[int] | np.ndarray,
    distances: list[float] | np.ndarray,
    outlier: float,
    masks: np.ndarray | None = None,
) -> np.ndarray:
    """Costmap float32 (8, H, W) from an instance-id image (H, W) or a mask stack (K, H, W) bool.

    Pixels of ids not listed in `instance_ids` stay 0 (uncovered). With a mask stack the masks
    may overlap and the overlapping pixels carry the sum of the encodings.
    """
    ids = np.asarray(instance_ids, dtype=np.int64).reshape(-1)
    dist = np.asarray(distances, dtype=np.float64).reshape(-1)
    if ids.shape != dist.shape:
        raise ValueError(
            f"instance_ids has {ids.size} entries but distances has {dist.size}; "
            "the planner must give one distance per instance"
        )
    if masks is None:
        if instances is None:
            raise ValueError("give either an instance-id image or a mask stack")
        inst = np.asarray(instances)
        if inst.ndim != 2:
            raise ValueError(f"instances must be (H, W), got shape {inst.shape}")
    elif masks.ndim != 3 or masks.shape[0] != ids.size:
        raise ValueError(f"masks must be (K={ids.size}, H, W) bool, got shape {masks.shape}")
    enc = encode(normalise_distances(dist, outlier))
    if masks is not None:
        return paint(masks.astype(bool, copy=False), enc)
    painted = paint_ids(inst, ids, enc)
    return painted if painted is not None else paint(masks_from_ids(inst, ids), enc)


def paint_ids(instances: np.ndarray, ids: np.ndarray, encodings: np.ndarray) -> np.ndarray | None:
    """`paint` of the masks of distinct `ids` in an instance-id image, as a table lookup: each
    pixel takes its id's float32 encoding, uncovered pixels +0. The same bits as the mask
    product (which adds exact zeros to at most one encoding per pixel), at a fraction of
    its cost. None where the lookup does not apply (negative or repeated ids)."""
    if instances.size == 0 or not np.issubdtype(instances.dtype, np.integer):
        return None
    lo, hi = int(instances.min()), int(instances.max())
    if lo < 0 or (ids.size and (int(ids.min()) < 0 or np.unique(ids).size != ids.size)):
        return None
    table = np.zeros((max(hi, int(ids.max()) if ids.size else 0) + 1, N_CHANNELS), np.float32)
    table[ids] = encodings.astype(np.float32)
    h, w = instances.shape
    flat = table.take(instances.reshape(-1), axis=0)  # (H*W, 8); `take` beats fancy indexing
    return np.ascontiguousarray(flat.T).reshape(N_CHANNELS, h, w)


def costmap_from_guidance(guidance: object) -> np.ndarray:
    """Costmap from a `Guidance`-like object (instances, instance_ids, distances, outlier)."""
    return build_costmap(
        np.asarray(guidance.instances),  # type: ignore[attr-defined]
        guidance.instance_ids,  # type: ignore[attr-defined]
        guidance.distances,  # type: ignore[attr-defined]
        float(guidance.outlier),  # type: ignore[attr-defined]
    )
