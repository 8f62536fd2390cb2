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

from planner.core.errors import InputError
from planner.costmap import check_costmap
from planner.search._kernels import (
    DC,
    DR,
    STEP,
    heap1_pop,
    heap1_push,
    pad_costmap,
    trace_parents,
)

# Initial heap capacity; Dijkstra's frontier on a 2560^2 grid stays well under it.
_HEAP_SLOTS = 1 << 16


@nb.njit(cache=True)
def _field_kernel(cost, rows, cols, mpp, dist, src_index, next_hop, hk, hn, size, target, left):
    """Run Dijkstra over the padded flat costmap ``cost`` from a heap of ``size`` entries
    (``hk`` keys, ``hn`` unpadded flat cells), filling ``dist`` (metres), ``src_index`` and
    ``next_hop`` (flat index of the next cell toward the source, -1 at sources); all unpadded.
    With ``left[0] > 0`` it stops once that many cells flagged in ``target`` (one byte per
    unpadded cell) are final, clearing their flags; ``left[0] <= 0`` runs to the end.
    Returns the heap size left: 0 when done, > 0 when the heap is nearly full and the caller
    must grow it and call again (arrays are never reallocated in here; see ``_kernels``)."""
    width = cols + 2
    poffs = DR * width + DC  # neighbour offsets in the padded costmap
    qoffs = DR * cols + DC  # and in the unpadded outputs
    cap = hn.size
    while size > 0:
        if size + 8 > cap:
            return size  # room for one more expansion is not guaranteed: let the caller grow
        d = hk[0]
        q = heap1_pop(hk, hn, size)
        size -= 1
        # Lazy deletion: with positive move costs a cell is final when first popped, and only
        # its latest (least) key equals dist; older copies are larger and skipped.
        if d > dist[q]:
            continue
        if left[0] > 0 and target[q]:
            # q is final (see ``distance_field``'s note on stopping early).
            target[q] = 0
            left[0] -= 1
            if left[0] == 0:
                return 0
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
                heap1_push(hk, hn, size, nd, v)
                size += 1
    return size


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


def _reachable_targets(c: np.ndarray, src_flat: np.ndarray, targets_rc: np.ndarray) -> np.ndarray:
    """Flat indices of the distinct ``targets_rc`` cells on the grid that some source in
    ``src_flat`` can reach. Under the move model a diagonal move needs both orthogonal
    neighbours passable, so it can always be replaced by two straight moves: the cells
    reachable from a source are exactly its 4-connected component of passable cells."""
    import cv2  # here, not at import: only the bounded search needs it

    rows, cols = c.shape
    t = np.asarray(targets_rc, dtype=np.int64).reshape(-1, 2)
    on = (t[:, 0] >= 0) & (t[:, 0] < rows) & (t[:, 1] >= 0) & (t[:, 1] < cols)
    t_flat = np.unique(t[on, 0] * cols + t[on, 1])
    if src_flat.size == 0 or t_flat.size == 0:
        return t_flat[:0]
    _, lab = cv2.connectedComponents(np.isfinite(c).view(np.uint8), connectivity=4,
                                     ltype=cv2.CV_32S)
    lab = lab.ravel()
    src_labels = np.unique(lab[src_flat])
    # Label 0 is the impassable background; sources are passable, so it is never among them.
    return t_flat[np.isin(lab[t_flat], src_labels)]


def distance_field(costmap: np.ndarray, mpp: float, sources_rc: np.ndarray,
                   targets_rc: np.ndarray | None = None) -> Field:
    """Multi-source Dijkstra from ``sources_rc`` ((k, 2) int (row, col)) over ``costmap``
    (float32 cost per metre, >= 1 or inf) with ``mpp`` metres per pixel.

    Sources off the grid or on impassable cells are ignored (nothing can reach them); they
    keep their row in ``sources_rc`` so ``source_index`` still refers to the caller's array.
    Where two sources are equally near, the one expanded first wins (deterministic).

    ``targets_rc`` ((m, 2) int (row, col)), when given, lets the search stop once every target
    a source can reach is final. The field is then exact (dist, source, next hop, the very
    values the full search gives) at those targets and on their paths, not elsewhere. Why:
    move costs are positive, so Dijkstra pops keys in nondecreasing order and a cell's values
    are final when it is first popped with its own key: no later pop has a smaller key, so no
    later relaxation can lower its ``dist`` (only a strictly smaller ``dist`` rewrites
    ``src_index`` and ``next_hop``). Stopping after the last target's pop therefore changes no
    target's values, and each cell on a target's path (next hops) has a strictly smaller
    ``dist`` and was popped before it, so its values are final too. Ties resolve as in the
    full run because the pops up to that point are the same pops in the same order.
    Unreachable targets (another 4-connected component, see ``_reachable_targets``) are left
    out of the count, or the search would run to the end waiting for them.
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
    keep = np.flatnonzero(ok)
    src_flat = src[keep, 0] * cols + src[keep, 1]

    padded = pad_costmap(c).ravel()
    dist = np.full(rows * cols, np.inf, dtype=np.float64)
    src_index = np.full(rows * cols, -1, dtype=np.int32)
    next_hop = np.full(rows * cols, -1, dtype=np.int32)
    # Seed the heap with the sources at distance 0 (equal keys: any order is a valid heap).
    # A duplicate source cell keeps the first row that names it.
    cells, first = np.unique(src_flat, return_index=True)
    dist[cells] = 0.0
    src_index[cells] = keep[first].astype(np.int32)
    cap = max(_HEAP_SLOTS, 2 * cells.size + 16)
    hk = np.zeros(cap, dtype=np.float64)
    hn = np.zeros(cap, dtype=np.int32)
    hn[: cells.size] = cells
    size = cells.size
    target = np.zeros(1, dtype=np.uint8)
    left = np.zeros(1, dtype=np.int64)  # 0: run to the end
    if targets_rc is not None:
        t_flat = _reachable_targets(c, cells, targets_rc)
        if t_flat.size == 0:
            size = 0  # nothing to wait for: every target is unreachable (or there is none)
        target = np.zeros(rows * cols, dtype=np.uint8)
        target[t_flat] = 1
        left[0] = t_flat.size
    while size > 0:
        size = _field_kernel(padded, np.int64(rows), np.int64(cols), np.float64(mpp), dist,
                             src_index, next_hop, hk, hn, np.int64(size), target, left)
        if size > 0:  # rare: the heap filled up; double it and resume where it stopped
            hk = np.concatenate([hk, np.empty_like(hk)])
            hn = np.concatenate([hn, np.empty_like(hn)])
    return Field(dist_m=dist.reshape(rows, cols), source_index=src_index.reshape(rows, cols),
                 next_hop=next_hop.reshape(rows, cols), sources_rc=src, mpp=float(mpp))
