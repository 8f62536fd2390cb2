"""Grid path -> drivable polyline, by line of sight in the rover C-space.

Greedy string pulling: from the current waypoint, jump to the farthest later path cell that a
straight segment reaches without touching an obstacle cell; repeat until the goal. Every
polyline segment replaces a stretch of the grid path between the same two cells, so the
polyline is never longer than the grid path (triangle inequality) and keeps both endpoints.

The segment test is exact and conservative: it visits every cell whose closed square (side 1,
centred on the cell) the segment meets, including the cells on both sides when the segment
passes exactly through a cell corner (a supercover, in integer arithmetic, so no rounding can
miss a cell). In the C-space a free cell means the rover centred there is clear, so a polyline
over free cells only is collision-free for the rover.

On a costmap with cost layers (slope, step) free is not enough: a shortcut must not cross what
the grid path went round. With ``cost`` given, a segment replaces a stretch of the path only
when it is free *and* its cost, integrated over the cells it crosses (``segment_cost``: each
cell's cost per metre times the length of the segment inside it), is no more than the cost of
that stretch under the searches' move model; on a uniform map that is always so (the triangle
inequality), so the rule only bites where costs differ. From each waypoint the segment is then
extended along the path while it stays acceptable (the first refused extension ends it), which
is linear in the path's length for each waypoint rather than quadratic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from planner.core.errors import InputError

BLOCKED_PATH_CELL_COST = 1.0e6


@dataclass(frozen=True)
class Waypoints:
    """A simplified path: ``polyline`` (n, 2) float64 (row, col) cell coordinates, start to
    goal; ``indices`` the positions in the grid path they came from; lengths in metres of the
    grid path (its cell staircase) and of the polyline."""

    polyline: np.ndarray
    indices: np.ndarray
    grid_length_m: float
    polyline_length_m: float


@nb.njit(cache=True)
def segment_free(blocked: np.ndarray, r0: int, c0: int, r1: int, c1: int) -> bool:
    """True if the segment between cell centres (r0, c0) and (r1, c1) meets no blocked cell.

    Supercover walk: the next cell boundary crossed is along x (columns) when
    ``(2 ix + 1) dy < (2 iy + 1) dx``, compared in integers; on equality the segment passes
    through a corner and both side cells are checked too.
    """
    dx = abs(c1 - c0)
    dy = abs(r1 - r0)
    sx = 1 if c1 > c0 else -1
    sy = 1 if r1 > r0 else -1
    x = c0
    y = r0
    if blocked[y, x]:
        return False
    ix = 0
    iy = 0
    while ix < dx or iy < dy:
        decision = (1 + 2 * ix) * dy - (1 + 2 * iy) * dx
        if decision == 0:
            if blocked[y, x + sx] or blocked[y + sy, x]:
                return False
            x += sx
            y += sy
            ix += 1
            iy += 1
        elif decision < 0:
            x += sx
            ix += 1
        else:
            y += sy
            iy += 1
        if blocked[y, x]:
            return False
    return True


@nb.njit(cache=True)
def _simplify_kernel(rows: np.ndarray, cols: np.ndarray, blocked: np.ndarray) -> np.ndarray:
    """Indices of the kept path cells (greedy farthest line of sight)."""
    n = rows.size
    keep = np.empty(n, dtype=np.int64)
    keep[0] = 0
    m = 1
    i = 0
    while i < n - 1:
        j = n - 1
        # Farthest first; the next path cell is always accepted (it is one grid move, and
        # the path is the caller's: a diagonal step past a blocked corner stays as given).
        while j > i + 1 and not segment_free(blocked, rows[i], cols[i], rows[j], cols[j]):
            j -= 1
        keep[m] = j
        m += 1
        i = j
    return keep[:m].copy()


@nb.njit(cache=True)
def segment_cost(cost: np.ndarray, r0: int, c0: int, r1: int, c1: int) -> float:
    """Cost of the straight segment between cell centres (r0, c0) and (r1, c1), in cells (times
    ``mpp`` for metres): the sum over the cells it crosses of ``cost`` times the length of the
    segment inside the cell (a parametric grid walk; a corner touched in passing holds no
    length). ``inf`` if it crosses an impassable cell."""
    dr = r1 - r0
    dc = c1 - c0
    length = math.sqrt(dr * dr + dc * dc)
    if length == 0.0:
        return 0.0
    sr = 1 if dr > 0 else -1
    sc = 1 if dc > 0 else -1
    # Parameter t in [0, 1] of the next row / column boundary crossing (cells are unit squares
    # centred on integer coordinates) and its increment per cell.
    tr_next = 0.5 / abs(dr) if dr != 0 else math.inf
    tc_next = 0.5 / abs(dc) if dc != 0 else math.inf
    tr_step = 1.0 / abs(dr) if dr != 0 else math.inf
    tc_step = 1.0 / abs(dc) if dc != 0 else math.inf
    r = r0
    c = c0
    t = 0.0
    total = 0.0
    while True:
        t_next = min(tr_next, tc_next, 1.0)
        total += np.float64(cost[r, c]) * (t_next - t) * length
        if t_next >= 1.0:
            break
        t = t_next
        if tr_next < tc_next - 1e-12:
            r += sr
            tr_next += tr_step
        elif tc_next < tr_next - 1e-12:
            c += sc
            tc_next += tc_step
        else:  # through a corner: straight on to the diagonal cell
            r += sr
            c += sc
            tr_next += tr_step
            tc_next += tc_step
    return total


@nb.njit(cache=True)
def _simplify_cost_kernel(rows: np.ndarray, cols: np.ndarray, blocked: np.ndarray,
                          cost: np.ndarray, cum: np.ndarray) -> np.ndarray:
    """Indices of the kept path cells: from each waypoint, extend along the path while the
    segment is free and no costlier than the stretch it replaces (``cum``: the path's
    cumulative cost in cells)."""
    n = rows.size
    keep = np.empty(n, dtype=np.int64)
    keep[0] = 0
    m = 1
    i = 0
    while i < n - 1:
        j = i + 1
        while j + 1 < n:
            k = j + 1
            if not segment_free(blocked, rows[i], cols[i], rows[k], cols[k]):
                break
            seg = segment_cost(cost, rows[i], cols[i], rows[k], cols[k])
            if seg > (cum[k] - cum[i]) * (1.0 + 1e-9) + 1e-9:
                break
            j = k
        keep[m] = j
        m += 1
        i = j
    return keep[:m].copy()


def _path_cost_cells(path: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """Cumulative cost along an 8-connected path, in cells: the searches' move model, each
    step ``step * (c[a] + c[b]) / 2``."""
    c = cost[path[:, 0], path[:, 1]].astype(np.float64)
    # A blocked path cell (the rover's own position in a fresh detection's margin) would make
    # every later difference inf - inf; it is followed cell by cell anyway.
    c = np.where(np.isfinite(c), c, BLOCKED_PATH_CELL_COST)
    step = np.hypot(*np.diff(path, axis=0).T.astype(np.float64)) if len(path) > 1 \
        else np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(step * (c[1:] + c[:-1]) / 2.0)])


def _staircase_length_px(path: np.ndarray) -> float:
    d = np.abs(np.diff(path, axis=0))
    diag = np.minimum(d[:, 0], d[:, 1])
    return float(np.sum(np.maximum(d[:, 0], d[:, 1]) - diag) + np.sqrt(2.0) * np.sum(diag))


def grid_length_m(path: np.ndarray, mpp: float) -> float:
    """Length in metres of an 8-connected grid path ``(n, 2)`` (its cell staircase)."""
    return _staircase_length_px(np.asarray(path, dtype=np.int64)) * mpp


def polyline_length_m(polyline: np.ndarray, mpp: float) -> float:
    """Length in metres of a polyline ``(m, 2)`` of cell coordinates."""
    seg = np.diff(np.asarray(polyline, dtype=np.float64), axis=0)
    return float(np.hypot(seg[:, 0], seg[:, 1]).sum()) * mpp


def simplify(path: np.ndarray, blocked: np.ndarray, mpp: float,
             cost: np.ndarray | None = None) -> Waypoints:
    """Simplify a grid ``path`` ((n, 2) int (row, col), 8-connected, start to goal) into a
    polyline whose segments cross no True cell of ``blocked`` (the rover C-space obstacle
    mask, e.g. ``~np.isfinite(costmap)``). ``mpp`` is metres per pixel. With ``cost`` (the
    costmap, cost per metre, of ``blocked``'s shape) a segment must also cost no more than the
    stretch of path it replaces (module doc).

    A path cell that is itself blocked (say the rover stands in an obstacle's margin that a
    sensor just found) cannot see anything, so the polyline follows the path cell by cell
    around it: it is never less clear than the path. Raises ``InputError`` if the path is
    empty, leaves the grid or steps more than one cell.
    """
    p = np.asarray(path)
    mask = np.ascontiguousarray(blocked, dtype=bool)
    if mask.ndim != 2:
        raise InputError(f"obstacle mask must be 2-D, got shape {mask.shape}")
    if p.ndim != 2 or p.shape[1] != 2 or len(p) == 0 or not np.issubdtype(p.dtype, np.integer):
        raise InputError(f"path must be a non-empty (n, 2) integer array of (row, col), got "
                         f"shape {p.shape} dtype {p.dtype}")
    if not (np.isfinite(mpp) and mpp > 0):
        raise InputError(f"metres per pixel must be finite and > 0, got {mpp}")
    p = p.astype(np.int64)
    r, c = p[:, 0], p[:, 1]
    if r.min() < 0 or c.min() < 0 or r.max() >= mask.shape[0] or c.max() >= mask.shape[1]:
        raise InputError(f"path leaves the {mask.shape[0]} x {mask.shape[1]} obstacle mask")
    if len(p) > 1 and np.abs(np.diff(p, axis=0)).max() > 1:
        raise InputError("path must be 8-connected (each step at most one cell)")
    if cost is None:
        idx = _simplify_kernel(np.ascontiguousarray(r), np.ascontiguousarray(c), mask)
    else:
        cm = np.ascontiguousarray(cost, dtype=np.float32)
        if cm.shape != mask.shape:
            raise InputError(f"costmap {cm.shape} and obstacle mask {mask.shape} must be of "
                             f"one shape")
        idx = _simplify_cost_kernel(np.ascontiguousarray(r), np.ascontiguousarray(c), mask,
                                    cm, _path_cost_cells(p, cm))
    poly = p[idx].astype(np.float64)
    return Waypoints(polyline=poly, indices=idx, grid_length_m=grid_length_m(p, mpp),
                     polyline_length_m=polyline_length_m(poly, mpp))
