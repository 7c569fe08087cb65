"""Shortest paths over occupancy grids: the 16-connected graph over free cells that the
simulator's geodesic expert, the TANGO baseline's BEV planner and the safety layer's free-path
fallback search, and the path back out of a search's predecessors."""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix

# (drow, dcol) moves and the cells each one must find free besides its end cell
_MOVES: tuple[tuple[int, int, tuple[tuple[int, int], ...]], ...] = (
    (0, 1, ()),
    (1, 0, ()),
    (1, 1, ((0, 1), (1, 0))),
    (1, -1, ((0, -1), (1, 0))),
    (1, 2, ((0, 1), (1, 1))),
    (2, 1, ((1, 0), (1, 1))),
    (2, -1, ((1, 0), (1, -1))),
    (1, -2, ((0, -1), (1, -1))),
)


def _shift_ok(free: np.ndarray, dr: int, dc: int) -> np.ndarray:
    """ok[i, j] = free[i + dr, j + dc] (False outside the grid)."""
    rows, cols = free.shape
    out = np.zeros_like(free)
    r0, r1 = max(0, -dr), min(rows, rows - dr)
    c0, c1 = max(0, -dc), min(cols, cols - dc)
    out[r0:r1, c0:c1] = free[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
    return out


def grid_graph(free: np.ndarray, resolution: float) -> tuple[csr_matrix, np.ndarray]:
    """Sparse symmetric graph over free cells; returns (graph, node index per cell or -1)."""
    node = np.full(free.shape, -1, dtype=np.int64)
    node[free] = np.arange(int(free.sum()))
    src, dst, wgt = [], [], []
    for dr, dc, via in _MOVES:
        ok = free & _shift_ok(free, dr, dc)
        for vr, vc in via:
            ok &= _shift_ok(free, vr, vc)
        i, j = np.nonzero(ok)
        src.append(node[i, j])
        dst.append(node[i + dr, j + dc])
        wgt.append(np.full(len(i), resolution * np.hypot(dr, dc)))
    s, d, w = np.concatenate(src), np.concatenate(dst), np.concatenate(wgt)
    n = int(free.sum())
    graph = csr_matrix(
        (np.concatenate([w, w]), (np.concatenate([s, d]), np.concatenate([d, s]))), shape=(n, n)
    )
    return graph, node


def chain_to(pred: np.ndarray, end: int) -> list[int]:
    """Node indices from a search's source to `end` (source first), following scipy's
    predecessor array (negative at the source); `end` must have been reached."""
    chain = [int(end)]
    while pred[chain[-1]] >= 0:
        chain.append(int(pred[chain[-1]]))
    chain.reverse()
    return chain
