"""Multi-source distance field: one Dijkstra pass from many sources over the whole grid.

From the set of pit-rim goal cells it gives every cell its least path cost (metres) to the
nearest source, which source that is, and the next cell toward it, so the route to the rim from
any landing zone is a parent walk instead of a new search. Same move model as the other
searches (``planner.search._kernels``): path costs here equal the A* costs to the nearest goal.
Because the model is symmetric, "from the sources" and "to the sources" are the same field.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numba as nb
import numpy as np

from planner.costmap import check_costmap
from planner.errors import InputError
from planner.search._kernels import (
    DC,
    DR,
    STEP,
    grow,
    heap1_pop,
    heap1_push,
    pad_costmap,
    trace_parents,
)


@nb.njit(cache=True)
def _field_kernel(cost, rows, cols, src_flat, mpp, dist, src_index, next_hop, hk, hn):
    """Dijkstra from every flat (unpadded) cell in ``src_flat`` over the padded flat costmap
    ``cost``. Fills ``dist`` (metres), ``src_index`` (position in ``src_flat``) and
    ``next_hop`` (flat index of the next cell toward the source, -1 at sources), all unpadded
    and pre-set to inf / -1. Returns the heap arrays (they may have grown)."""
    width = cols + 2
    poffs = DR * width + DC  # neighbour offsets in the padded costmap
    qoffs = DR * cols + DC  # and in the unpadded outputs
    size = 0
    for i in range(src_flat.size):
        q = src_flat[i]
        if dist[q] == 0.0:
            continue  # a duplicate source: the first one keeps the cell
        dist[q] = 0.0
        src_index[q] = i
        if size == hn.size:
            hk = grow(hk)
            hn = grow(hn)
        heap1_push(hk, hn, size, 0.0, q)
        size += 1

    while size > 0:
        d = hk[0]
        q = heap1_pop(hk, hn, size)
        size -= 1
        # Lazy deletion without a closed array: with positive move costs a cell is final when
        # first popped, and only its latest (least) key equals dist; older copies are larger.
        if d > dist[q]:
            continue
        ur = q // cols
        uc = q - ur * cols
        p = (ur + 1) * width + uc + 1
        cu = np.float64(cost[p])
        s = src_index[q]
        for k in range(8):
            cv = np.float64(cost[p + poffs[k]])
            if cv == np.inf:
                continue
            if k >= 4 and (cost[p + DR[k] * width] == np.inf or cost[p + DC[k]] == np.inf):
                continue  # no corner cutting between two blocked orthogonal neighbours
            v = q + qoffs[k]
            nd = d + mpp * STEP[k] * (cu + cv) * 0.5
            if nd < dist[v]:
                dist[v] = nd
                src_index[v] = s
                next_hop[v] = q
                if size == hn.size:
                    hk = grow(hk)
                    hn = grow(hn)
                heap1_push(hk, hn, size, nd, v)
                size += 1
    return hk, hn


@dataclass(frozen=True)
class Field:
    """Least cost to the nearest source for every cell of a ``(rows, cols)`` grid.

    ``dist_m`` float64 metres (inf where no source is reachable); ``source_index`` int32, the
    row in ``sources_rc`` of the source reached (-1 where unreachable); ``next_hop`` int32, the
    flat index ``row * cols + col`` of the next cell on the way to that source (-1 at sources
    and unreachable cells).
    """

    dist_m: np.ndarray
    source_index: np.ndarray
    next_hop: np.ndarray
    sources_rc: np.ndarray
    mpp: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.dist_m.shape

    def path_from(self, cell: Sequence[int] | np.ndarray) -> np.ndarray | None:
        """(n, 2) int64 (row, col) path from ``cell`` to its nearest source, both inclusive;
        None if no source is reachable from ``cell`` (or it is off the grid)."""
        r, c = (int(x) for x in cell)
        rows, cols = self.shape
        if not (0 <= r < rows and 0 <= c < cols) or not np.isfinite(self.dist_m[r, c]):
            return None
        flat = trace_parents(self.next_hop.ravel(), np.int64(r * cols + c))
        return np.stack([flat // cols, flat % cols], axis=1)


def distance_field(costmap: np.ndarray, mpp: float, sources_rc: np.ndarray) -> Field:
    """Multi-source Dijkstra from ``sources_rc`` ((k, 2) int (row, col)) over ``costmap``
    (float32 cost per metre, >= 1 or inf) with ``mpp`` metres per pixel.

    Sources off the grid or on impassable cells are ignored (nothing can reach them); they
    keep their row in ``sources_rc`` so ``source_index`` still refers to the caller's array.
    Where two sources are equally near, the one processed first wins (deterministic).
    """
    c = check_costmap(costmap, mpp)
    rows, cols = c.shape
    if (rows + 2) * (cols + 2) >= 2**31:
        raise InputError(f"costmap of {rows} x {cols} cells is too large for int32 indices")
    src = np.asarray(sources_rc)
    if src.ndim != 2 or src.shape[1] != 2 or not np.issubdtype(src.dtype, np.integer):
        raise InputError(f"field sources must be a (k, 2) integer array of (row, col), "
                         f"got shape {src.shape} dtype {src.dtype}")
    src = src.astype(np.int64)
    ok = (src[:, 0] >= 0) & (src[:, 0] < rows) & (src[:, 1] >= 0) & (src[:, 1] < cols)
    ok[ok] = np.isfinite(c[src[ok, 0], src[ok, 1]])
    # Ignored sources become -1 in the flat list; the kernel gets only the valid ones, in
    # order, and their positions are mapped back to the caller's rows afterwards.
    keep = np.flatnonzero(ok)
    src_flat = src[keep, 0] * cols + src[keep, 1]

    padded = pad_costmap(c).ravel()
    dist = np.full(rows * cols, np.inf, dtype=np.float64)
    src_index = np.full(rows * cols, -1, dtype=np.int32)
    next_hop = np.full(rows * cols, -1, dtype=np.int32)
    cap = max(1024, 4 * (rows + cols) + 2 * keep.size)
    hk = np.empty(cap, dtype=np.float64)
    hn = np.empty(cap, dtype=np.int32)
    _field_kernel(padded, np.int64(rows), np.int64(cols), src_flat.astype(np.int64),
                  np.float64(mpp), dist, src_index, next_hop, hk, hn)
    reached = src_index >= 0
    src_index[reached] = keep[src_index[reached]].astype(np.int32)
    return Field(dist_m=dist.reshape(rows, cols), source_index=src_index.reshape(rows, cols),
                 next_hop=next_hop.reshape(rows, cols), sources_rc=src, mpp=float(mpp))
