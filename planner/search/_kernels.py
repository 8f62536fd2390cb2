"""Numba pieces shared by the grid searches: padding, 4-ary heaps, parent tracing.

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


# ---------------------------------------------------------------------------------------------
# Heaps are 4-ary (children of slot i at 4i+1..4i+4): half the depth of a binary heap and the
# children of a slot share a cache line; measured 15-35% faster than binary for both searches.
# Sifts move a hole (one write per level).
#
# No helper here reallocates an array: an array reassigned inside a search loop makes numba
# refcount it on every access (measured: 3/4 of the A* time). For the same reason these are
# plain calls rather than ``inline="always"`` (IR inlining left an incref/decref pair per call)
# and the pops have no top-level branch (it stopped numba pruning the refcounts of each call).
# ---------------------------------------------------------------------------------------------

# Lazy-deletion heap with one key, for the Dijkstra field: a cell is pushed again when its
# distance improves and stale copies are skipped when popped. Over a whole grid Dijkstra
# pushes each cell ~1.01 times, so the position index of a decrease-key heap costs more than
# it saves. The caller keeps ``size`` and grows the arrays between kernel calls.


@nb.njit(cache=True)
def heap1_push(hk: np.ndarray, hn: np.ndarray, size: int, k: float, node: int) -> None:
    """Insert ``node`` with key ``k`` into a heap of ``size`` slots (capacity checked by the
    caller); the heap then has ``size + 1`` slots."""
    i = size
    while i > 0:
        p = (i - 1) >> 2
        if hk[p] <= k:
            break
        hk[i] = hk[p]
        hn[i] = hn[p]
        i = p
    hk[i] = k
    hn[i] = node


@nb.njit(cache=True)
def heap1_pop(hk: np.ndarray, hn: np.ndarray, size: int) -> int:
    """Remove and return the least node of a heap of ``size`` > 0 slots (now ``size - 1``).
    Read its key from ``hk[0]`` first."""
    top = hn[0]
    size -= 1
    k = hk[size]
    node = hn[size]
    i = 0
    while True:
        c = 4 * i + 1
        if c >= size:
            break
        e = min(c + 4, size)
        b = c
        bk = hk[c]
        for j in range(c + 1, e):
            if hk[j] < bk:
                b = j
                bk = hk[j]
        if bk >= k:
            break
        hk[i] = bk
        hn[i] = hn[b]
        i = b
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


# Indexed heap with key (k1, k2) and decrease-key, for A*: k1 = f and k2 = h, so among equal
# f the node nearer the goal (larger g) comes first, which cuts expansions on open ground where
# many cells tie. ``pos[cell]`` is the cell's slot while it is on the heap (>= 0); the caller
# owns the meaning of negative values. A* on an 8-connected grid improves a cell's g ~2.5 times
# before expanding it, so decrease-key (one entry per cell, at most one slot per cell in all)
# beats pushing stale copies here.


@nb.njit(cache=True)
def heap2_sift_up(hk1: np.ndarray, hk2: np.ndarray, hn: np.ndarray, pos: np.ndarray, i: int,
                  k1: float, k2: float, node: int) -> None:
    """Place ``node`` with key ``(k1, k2)`` at slot ``i`` or above (its key is <= the old one
    at ``i``; ``i == size`` inserts), keeping ``pos`` in step."""
    while i > 0:
        p = (i - 1) >> 2
        if hk1[p] < k1 or (hk1[p] == k1 and hk2[p] <= k2):
            break
        hk1[i] = hk1[p]
        hk2[i] = hk2[p]
        m = hn[p]
        hn[i] = m
        pos[m] = i
        i = p
    hk1[i] = k1
    hk2[i] = k2
    hn[i] = node
    pos[node] = i


@nb.njit(cache=True)
def heap2_pop(hk1: np.ndarray, hk2: np.ndarray, hn: np.ndarray, pos: np.ndarray,
              size: int) -> int:
    """Remove and return the least node of a heap of ``size`` > 0 slots (now ``size - 1``).
    The caller sets ``pos`` of the returned node."""
    top = hn[0]
    size -= 1
    k1 = hk1[size]
    k2 = hk2[size]
    node = hn[size]
    i = 0
    while True:
        c = 4 * i + 1
        if c >= size:
            break
        e = min(c + 4, size)
        b = c
        b1 = hk1[c]
        b2 = hk2[c]
        for j in range(c + 1, e):
            a1 = hk1[j]
            if a1 < b1 or (a1 == b1 and hk2[j] < b2):
                b = j
                b1 = a1
                b2 = hk2[j]
        if not (b1 < k1 or (b1 == k1 and b2 < k2)):
            break
        hk1[i] = b1
        hk2[i] = b2
        m = hn[b]
        hn[i] = m
        pos[m] = i
        i = b
    hk1[i] = k1
    hk2[i] = k2
    hn[i] = node
    pos[node] = i
    return top
