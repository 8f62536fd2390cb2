"""Reference Dijkstra and path costing in plain Python: the test oracle for the compiled searches.

Deliberately simple and independent of the numba kernels (its own neighbour loop, ``heapq``):
slow, for grids of a few thousand cells. Same move model as ``planner.search._kernels``: a move
between 8-neighbours ``a`` and ``b`` costs ``mpp * step * (c[a] + c[b]) / 2`` (step 1 or
sqrt 2), is impossible if either cell is ``inf``, and a diagonal move needs both orthogonally
adjacent cells passable.
"""

from __future__ import annotations

import heapq
import itertools
import math

import numpy as np

_MOVES = [(-1, 0), (0, 1), (1, 0), (0, -1), (-1, 1), (1, 1), (1, -1), (-1, -1)]


def move_cost(costmap: np.ndarray, mpp: float, a: tuple[int, int], b: tuple[int, int]) -> float:
    """Cost in metres of one move from cell ``a`` to cell ``b`` (row, col); ``inf`` if the
    move is not allowed (not 8-neighbours, off the grid, impassable, or a corner cut)."""
    rows, cols = costmap.shape
    (ra, ca), (rb, cb) = a, b
    dr, dc = rb - ra, cb - ca
    if max(abs(dr), abs(dc)) != 1:
        return math.inf
    if not (0 <= ra < rows and 0 <= ca < cols and 0 <= rb < rows and 0 <= cb < cols):
        return math.inf
    c_a, c_b = float(costmap[ra, ca]), float(costmap[rb, cb])
    if math.isinf(c_a) or math.isinf(c_b):
        return math.inf
    if dr != 0 and dc != 0:
        if math.isinf(float(costmap[ra + dr, ca])) or math.isinf(float(costmap[ra, ca + dc])):
            return math.inf
        step = math.sqrt(2.0)
    else:
        step = 1.0
    return mpp * step * (c_a + c_b) * 0.5


def path_cost(costmap: np.ndarray, mpp: float, path: np.ndarray) -> float:
    """Summed move cost (metres) of a ``(n, 2)`` (row, col) path; ``inf`` if any move is not
    allowed or a cell is impassable; 0 for a single passable cell."""
    p = [(int(r), int(c)) for r, c in np.asarray(path)]
    if not p:
        return math.inf
    r0, c0 = p[0]
    rows, cols = costmap.shape
    if not (0 <= r0 < rows and 0 <= c0 < cols) or math.isinf(float(costmap[r0, c0])):
        return math.inf
    return float(sum(move_cost(costmap, mpp, a, b) for a, b in itertools.pairwise(p)))


def dijkstra(costmap: np.ndarray, mpp: float, source: tuple[int, int]) -> np.ndarray:
    """Least cost in metres from ``source`` (row, col) to every cell, float64 ``(rows, cols)``;
    ``inf`` where unreachable (everywhere if the source is off the grid or impassable)."""
    rows, cols = costmap.shape
    dist = np.full((rows, cols), math.inf)
    sr, sc = int(source[0]), int(source[1])
    if not (0 <= sr < rows and 0 <= sc < cols) or math.isinf(float(costmap[sr, sc])):
        return dist
    dist[sr, sc] = 0.0
    heap = [(0.0, sr, sc)]
    done = np.zeros((rows, cols), dtype=bool)
    while heap:
        d, r, c = heapq.heappop(heap)
        if done[r, c]:
            continue
        done[r, c] = True
        for dr, dc in _MOVES:
            nr, nc = r + dr, c + dc
            w = move_cost(costmap, mpp, (r, c), (nr, nc))
            if w < math.inf and d + w < dist[nr, nc]:
                dist[nr, nc] = d + w
                heapq.heappush(heap, (d + w, nr, nc))
    return dist
