"""The object topological map G = (N, E) as plain numpy arrays (paper §III-A).

Node = one object instance in one map image. Edges are undirected and stored once each
(`edge_src`, `edge_dst`, `edge_weight`); weight 0 joins two nodes of one physical object.
Masks are stored compactly as packed bits of each node's bounding-box crop.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

BUILDER_VERSION = "gt-delaunay-2"  # 2: temporal bridge edges


class MapError(Exception):
    """A map file or map content that cannot be used; the message names the file or value."""


@dataclass
class PackedMasks:
    """Per-node boolean masks: bbox (r0, c0, r1, c1) exclusive end + packed bits of the crop."""

    bbox: np.ndarray  # (N, 4) int32
    offsets: np.ndarray  # (N + 1,) int64 into bits
    bits: np.ndarray  # (total,) uint8

    @staticmethod
    def pack(masks: list[np.ndarray]) -> PackedMasks:
        bbox = np.zeros((len(masks), 4), np.int32)
        chunks: list[np.ndarray] = []
        offsets = np.zeros(len(masks) + 1, np.int64)
        for i, m in enumerate(masks):
            rows = np.flatnonzero(m.any(axis=1))
            cols = np.flatnonzero(m.any(axis=0))
            r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
            bbox[i] = (r0, c0, r1, c1)
            chunk = np.packbits(m[r0:r1, c0:c1].ravel())
            chunks.append(chunk)
            offsets[i + 1] = offsets[i] + chunk.size
        bits = np.concatenate(chunks) if chunks else np.zeros(0, np.uint8)
        return PackedMasks(bbox, offsets, bits)

    def unpack(self, i: int, shape: tuple[int, int]) -> np.ndarray:
        r0, c0, r1, c1 = (int(v) for v in self.bbox[i])
        n = (r1 - r0) * (c1 - c0)
        crop = np.unpackbits(self.bits[self.offsets[i] : self.offsets[i + 1]], count=n)
        out = np.zeros(shape, bool)
        out[r0:r1, c0:c1] = crop.reshape(r1 - r0, c1 - c0).astype(bool)
        return out


@dataclass
class TopoMap:
    """Arrays of one map. N nodes, E undirected edges, T map images."""

    node_image: np.ndarray  # (N,) int32 map image index
    node_instance: np.ndarray  # (N,) int32 source instance id (GT object id in the GT setting)
    node_point: np.ndarray  # (N, 3) float64 world point of the mask centroid
    node_center: np.ndarray  # (N, 2) float32 pixel centroid (u, v)
    node_area: np.ndarray  # (N,) int32 mask pixels
    masks: PackedMasks
    edge_src: np.ndarray  # (E,) int32
    edge_dst: np.ndarray  # (E,) int32
    edge_weight: np.ndarray  # (E,) float64, 0 = same object
    image_poses: np.ndarray  # (T, 3) float64 camera pose of each map image
    image_shape: tuple[int, int]  # (H, W) of the map images
    intrinsics: tuple[float, float, float, float]
    camera_height: float
    scene_seed: int
    builder_version: str = BUILDER_VERSION
    source: str = ""  # traversal file it was built from, for messages
    categories: dict[int, str] = field(default_factory=dict)  # object id -> name, when known
    scene_version: int = 0  # the simulator scene's generator version; 0: unknown / real camera
    _by_image: list[np.ndarray] | None = field(default=None, repr=False, compare=False)

    @property
    def num_nodes(self) -> int:
        return int(self.node_image.size)

    @property
    def num_images(self) -> int:
        return int(self.image_poses.shape[0])

    def mask(self, node: int) -> np.ndarray:
        """Boolean (H, W) mask of one node."""
        return self.masks.unpack(node, self.image_shape)

    def nodes_of_image(self, image: int) -> np.ndarray:
        """Node ids of one map image (cached index)."""
        if self._by_image is None:
            order = np.argsort(self.node_image, kind="stable")
            bounds = np.searchsorted(self.node_image[order], np.arange(self.num_images + 1))
            self._by_image = [order[bounds[t] : bounds[t + 1]] for t in range(self.num_images)]
        return self._by_image[image]

    def nodes_of_object(self, instance_id: int) -> np.ndarray:
        return np.flatnonzero(self.node_instance == instance_id)

    def check(self) -> None:
        """Raise MapError when arrays disagree (wrong lengths, edges out of range)."""
        n = self.num_nodes
        for name in ("node_instance", "node_point", "node_center", "node_area"):
            if getattr(self, name).shape[0] != n:
                raise MapError(
                    f"map {self.source!r}: {name} has {getattr(self, name).shape[0]} rows, expected {n}"
                )
        if self.masks.bbox.shape[0] != n or self.masks.offsets.shape[0] != n + 1:
            raise MapError(f"map {self.source!r}: masks do not match {n} nodes")
        e = self.edge_src.size
        if self.edge_dst.size != e or self.edge_weight.size != e:
            raise MapError(f"map {self.source!r}: edge arrays differ in length")
        if e and (
            min(self.edge_src.min(), self.edge_dst.min()) < 0
            or max(self.edge_src.max(), self.edge_dst.max()) >= n
        ):
            raise MapError(f"map {self.source!r}: edge endpoint outside 0..{n - 1}")
        if n and (self.node_image.min() < 0 or self.node_image.max() >= self.num_images):
            raise MapError(
                f"map {self.source!r}: node image index outside 0..{self.num_images - 1}"
            )
