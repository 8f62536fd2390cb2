"""Numba pieces shared by the grid searches: padding, binary heaps, parent tracing.

Move model (binding for every search here and for D* Lite): a costmap holds cost per metre
(1.0 free, >= 1 with extra cost, ``inf`` impassable). A move between 8-neighbours ``a`` and
``b`` costs ``mpp * step * (c[a] + c[b]) / 2`` with ``step`` 1 (straight) or sqrt(2)
(diagonal), infinite if either cell is. A diagonal move is allowed only when both orthogonally
adjacent cells are passable: the rover may not squeeze between two obstacles that touch at a
corner. Costs are summed in float64 so two float32 costs add without rounding.

The searches run on a copy of the costmap padded with one ring of ``inf`` cells: every
neighbour of a real cell is then inside the array, so the inner loop needs no bounds checks.

Note on ``cache=True``: numba caches each kernel on its own source file, so after editing this
module delete ``planner/search/__pycache__`` or the callers may keep their old compiled copy.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

SQRT2 = math.sqrt(2.0)

# 8-neighbour offsets; the first four are straight, the last four diagonal.
DR = np.array([-1, 0, 1, 0, -1, 1, 1, -1], dtype=np.int64)
DC = np.array([0, 1, 0, -1, 1, 1, -1, -1], dtype=np.int64)
STEP = np.array([1.0, 1.0, 1.0, 1.0, SQRT2, SQRT2, SQRT2, SQRT2], dtype=np.float64)


def pad_costmap(costmap: np.ndarray) -> np.ndarray:
    """``(rows + 2, cols + 2)`` float32 copy of ``costmap`` with a ring of ``inf`` around it."""
    rows, cols = costmap.shape
    padded = np.full((rows + 2, cols + 2), np.inf, dtype=np.float32)
    padded[1:-1, 1:-1] = costmap
    return padded


@nb.njit(cache=True)
def grow(a: np.ndarray) -> np.ndarray:
    """A copy of the 1-D array ``a`` with twice the capacity (heaps grow instead of failing)."""
    out = np.empty(2 * a.size, dtype=a.dtype)
    out[: a.size] = a
    return out


# ---------------------------------------------------------------------------------------------
# Binary min-heap with a two-part key (k1, k2), ordered lexicographically, for A*: k1 = f and
# k2 = h, so among equal f the node nearer the goal (larger g) comes first, which cuts the
# expansions on open ground where many cells tie. Sift with a hole (one write per level).
# ---------------------------------------------------------------------------------------------


@nb.njit(cache=True, inline="always")
def heap2_push(hk1: np.ndarray, hk2: np.ndarray, hn: np.ndarray, size: int,
               k1: float, k2: float, node: int) -> None:
    """Insert ``node`` with key ``(k1, k2)`` into a heap of ``size`` slots (capacity checked by
    the caller)."""
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if hk1[p] < k1 or (hk1[p] == k1 and hk2[p] <= k2):
            break
        hk1[i] = hk1[p]
        hk2[i] = hk2[p]
        hn[i] = hn[p]
        i = p
    hk1[i] = k1
    hk2[i] = k2
    hn[i] = node


@nb.njit(cache=True, inline="always")
def heap2_pop(hk1: np.ndarray, hk2: np.ndarray, hn: np.ndarray, size: int) -> int:
    """Remove and return the node with the least key from a heap of ``size`` > 0 slots; the
    heap then has ``size - 1`` slots."""
    top = hn[0]
    size -= 1
    if size > 0:
        k1 = hk1[size]
        k2 = hk2[size]
        node = hn[size]
        i = 0
        while True:
            c = 2 * i + 1
            if c >= size:
                break
            r = c + 1
            if r < size and (hk1[r] < hk1[c] or (hk1[r] == hk1[c] and hk2[r] < hk2[c])):
                c = r
            if hk1[c] < k1 or (hk1[c] == k1 and hk2[c] < k2):
                hk1[i] = hk1[c]
                hk2[i] = hk2[c]
                hn[i] = hn[c]
                i = c
            else:
                break
        hk1[i] = k1
        hk2[i] = k2
        hn[i] = node
    return top


# ---------------------------------------------------------------------------------------------
# Binary min-heap with a single key, for Dijkstra over the whole grid.
# ---------------------------------------------------------------------------------------------


@nb.njit(cache=True, inline="always")
def heap1_push(hk: np.ndarray, hn: np.ndarray, size: int, k: float, node: int) -> None:
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if hk[p] <= k:
            break
        hk[i] = hk[p]
        hn[i] = hn[p]
        i = p
    hk[i] = k
    hn[i] = node


@nb.njit(cache=True, inline="always")
def heap1_pop(hk: np.ndarray, hn: np.ndarray, size: int) -> int:
    top = hn[0]
    size -= 1
    if size > 0:
        k = hk[size]
        node = hn[size]
        i = 0
        while True:
            c = 2 * i + 1
            if c >= size:
                break
            if c + 1 < size and hk[c + 1] < hk[c]:
                c += 1
            if hk[c] < k:
                hk[i] = hk[c]
                hn[i] = hn[c]
                i = c
            else:
                break
        hk[i] = k
        hn[i] = node
    return top


@nb.njit(cache=True)
def trace_parents(parent: np.ndarray, node: int) -> np.ndarray:
    """Flat indices from ``node`` back along ``parent`` to the root (whose parent is -1),
    inclusive. Stops after ``parent.size`` steps so a corrupt (cyclic) array cannot hang."""
    n = 1
    v = node
    while parent[v] >= 0 and n <= parent.size:
        v = parent[v]
        n += 1
    out = np.empty(n, dtype=np.int64)
    v = node
    for i in range(n):
        out[i] = v
        v = parent[v]
    return out
