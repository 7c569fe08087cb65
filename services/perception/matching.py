"""GT instance matching and the costmap-size instance image."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from shared.topomap import TopoMap


def downsample_nearest(img: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Nearest subsample to `shape`: sample the centre of each output cell, which for
    240x320 -> 60x80 is exactly img[2::4, 2::4] (docs/architecture.md)."""
    h, w = img.shape
    rows = ((np.arange(shape[0]) + 0.5) * h / shape[0]).astype(np.int64)
    cols = ((np.arange(shape[1]) + 0.5) * w / shape[1]).astype(np.int64)
    return np.ascontiguousarray(img[np.ix_(rows, cols)])


class GtMatcher:
    """Matches instance ids to map nodes of the same id in images within `window` of the
    localised image. Index built once per map."""

    def __init__(self, topo: TopoMap, window: int) -> None:
        self.window = window
        order = np.argsort(topo.node_instance, kind="stable")
        ids, starts = np.unique(topo.node_instance[order], return_index=True)
        ends = np.append(starts[1:], order.size)
        self._nodes = {int(i): order[s:e] for i, s, e in zip(ids, starts, ends, strict=True)}
        self._image = topo.node_image

    def match(self, instance_ids: Sequence[int], center_image: int) -> list[list[int]]:
        out: list[list[int]] = []
        for inst in instance_ids:
            nodes = self._nodes.get(int(inst))
            if nodes is None:
                out.append([])
                continue
            near = np.abs(self._image[nodes] - center_image) <= self.window
            out.append(sorted(int(n) for n in nodes[near]))
        return out
