"""D* Lite (Koenig & Likhachev 2002, the optimised version of their Fig. 4) on an 8-connected grid.

The rover's online replanner: the orbital map misses small rocks, so when the rover's sensors
find new obstacles (or clear old ones) the cell costs change and the route is repaired rather
than searched from scratch (the paper's future work; D* is what MER used). The search runs
backwards from the goal, so ``g`` is cost-to-goal and changes near the rover, which moves, touch
only a small part of the search tree.

Move model (shared with ``planner.search.astar``): a costmap holds cost per metre (1.0 free,
>= 1 with extra cost, ``inf`` impassable). Moving between 8-neighbours ``a``, ``b`` costs
``mpp * step * (c[a] + c[b]) / 2`` with ``step`` 1 or sqrt(2), infinite if either cell is; a
diagonal move needs both orthogonally adjacent cells passable (no corner cutting). Costs are
held as float64, so two float32 costs add without rounding. Heuristic: octile distance times
``mpp`` times the least finite cost, which is consistent for this model.

The priority queue, the vertex updates and path extraction are numba kernels over preallocated
arrays (a binary heap with a position index per cell, so update and remove are O(log n);
``planner.search.dstar_kernels``); the class only owns the arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.core.errors import InputError
from planner.search.dstar_kernels import (
    _apply_changes,
    _compute_shortest_path,
    _extract_path,
    _h,
    _heap_insert,
)

# Relative shrink of the heuristic (see DStarLite._reset); keeps it consistent.
_H_DEFLATE = 1e-6

# 8-neighbour offsets; the first four are orthogonal.
_DR = np.array([-1, 0, 1, 0, -1, 1, 1, -1], dtype=np.int64)
_DC = np.array([0, 1, 0, -1, 1, 1, -1, -1], dtype=np.int64)


@dataclass(frozen=True)
class DStarResult:
    """One plan: ``path`` (n, 2) int (row, col) start..goal inclusive, or None if unreachable;
    ``cost_m`` the path cost in metres (inf if unreachable); ``expanded`` vertices expanded by
    this plan (0 when nothing changed since the previous one)."""

    path: np.ndarray | None
    cost_m: float
    expanded: int


# ---------------------------------------------------------------------------------------------
# Compiled kernels. Cells are flat indices r * cols + c. The heap holds (k1, k2, cell) per slot
# and hpos[cell] is its slot or -1; the heap size is hsize[0]. It is not the A* heap of
# planner.search._kernels: D* Lite's keys are lexicographic pairs (the algorithm needs k2) and
# it moves keys both ways and removes from any slot, while A*'s heap is on one key and only
# sifts up or pops; a shared two-key heap made the A* 1.6x slower (measured).
# ---------------------------------------------------------------------------------------------


def _check_cell(name: str, cell: tuple[int, int], shape: tuple[int, int]) -> tuple[int, int]:
    try:
        r, c = int(cell[0]), int(cell[1])
    except (TypeError, ValueError, IndexError):
        raise InputError(f"{name} must be a (row, col) pair of ints, got {cell!r}") from None
    if not (0 <= r < shape[0] and 0 <= c < shape[1]):
        raise InputError(f"{name} {(r, c)} lies outside the {shape[0]} x {shape[1]} costmap")
    return r, c


def _check_costs(name: str, costs: np.ndarray) -> None:
    if np.isnan(costs).any() or (costs <= 0).any():
        raise InputError(f"{name} must be > 0 per metre or inf (impassable); found NaN or <= 0")


class DStarLite:
    """Incremental shortest path from a moving ``start`` to a fixed ``goal`` on a costmap.

    ``costmap`` (rows, cols) cost per metre (inf impassable), ``mpp`` metres per pixel, cells
    (row, col). A start or goal on an impassable cell is allowed and simply unreachable. Use:
    ``plan()``, then as the rover drives ``move_start(cell)`` and, when it sees changes,
    ``update_cells(cells_rc, new_costs)``, then ``plan()`` again.
    """

    def __init__(self, costmap: np.ndarray, mpp: float, start: tuple[int, int],
                 goal: tuple[int, int]) -> None:
        cm = np.asarray(costmap)
        if cm.ndim != 2 or cm.size == 0:
            raise InputError(f"costmap must be a non-empty 2-D array, got shape {cm.shape}")
        if not (np.isfinite(mpp) and mpp > 0):
            raise InputError(f"mpp must be a finite number of metres per pixel > 0, got {mpp}")
        self._cost = np.array(cm, dtype=np.float64).ravel()
        _check_costs("costmap", self._cost)
        self._rows, self._cols = int(cm.shape[0]), int(cm.shape[1])
        self._mpp = float(mpp)
        sr, sc = _check_cell("start", start, cm.shape)
        gr, gc = _check_cell("goal", goal, cm.shape)
        self._start = sr * self._cols + sc
        self._goal = gr * self._cols + gc
        n = self._cost.size
        self._g = np.empty(n, dtype=np.float64)
        self._rhs = np.empty(n, dtype=np.float64)
        self._hk1 = np.empty(n, dtype=np.float64)
        self._hk2 = np.empty(n, dtype=np.float64)
        self._hcell = np.empty(n, dtype=np.int64)
        self._hpos = np.empty(n, dtype=np.int64)
        self._hsize = np.zeros(1, dtype=np.int64)
        self.expanded_total = 0
        self.expanded_last = 0
        self._reset()

    def _reset(self) -> None:
        """Initialize(): empty queue, km = 0, only the goal is locally inconsistent."""
        finite = self._cost[np.isfinite(self._cost)]
        # Least finite cost keeps the octile heuristic admissible and consistent. It is shrunk
        # by _H_DEFLATE because with free cells at the least cost h is often exact, so a
        # vertex's k1 ties the start's in exact arithmetic and k2 must decide; rounding can
        # flip such a tie and end the search before a stale vertex the path relies on is
        # repaired. Shrinking h turns those ties into a margin far above rounding error.
        self._hcost = float(finite.min()) if finite.size else 1.0
        self._hscale = self._mpp * self._hcost * (1.0 - _H_DEFLATE)
        self._km = 0.0
        self._g.fill(np.inf)
        self._rhs.fill(np.inf)
        self._hpos.fill(-1)
        self._hsize[0] = 0
        self._rhs[self._goal] = 0.0
        h = float(_h(self._start, self._goal, self._cols, self._hscale))
        _heap_insert(self._hk1, self._hk2, self._hcell, self._hpos, self._hsize,
                     self._goal, h, 0.0)

    @property
    def shape(self) -> tuple[int, int]:
        return self._rows, self._cols

    @property
    def start(self) -> tuple[int, int]:
        return divmod(self._start, self._cols)

    @property
    def goal(self) -> tuple[int, int]:
        return divmod(self._goal, self._cols)

    @property
    def costmap(self) -> np.ndarray:
        """A float32 copy of the current costmap (cost per metre)."""
        return self._cost.reshape(self._rows, self._cols).astype(np.float32)

    @property
    def cost_m(self) -> float:
        """Cost in metres from the current start to the goal as of the last plan (inf if
        unreachable). This is rhs(start), not g(start): the optimised termination test may stop
        with the start overconsistent (g > rhs), and rhs is then the exact one-step value."""
        return float(self._rhs[self._start])

    def plan(self) -> DStarResult:
        """Repair the search (ComputeShortestPath) and return the path from the current start."""
        n = _compute_shortest_path(
            self._cost, self._g, self._rhs, self._hk1, self._hk2, self._hcell, self._hpos,
            self._hsize, self._rows, self._cols, self._mpp, self._start, self._goal,
            self._hscale, self._km, _DR, _DC)
        self.expanded_last = int(n)
        self.expanded_total += int(n)
        cost = self.cost_m
        if not math.isfinite(cost):
            return DStarResult(None, math.inf, self.expanded_last)
        # A shortest path never revisits a cell, so rows * cols bounds its length.
        out = np.empty(self._cost.size, dtype=np.int64)
        k = _extract_path(self._cost, self._g, self._rows, self._cols, self._mpp,
                          self._start, self._goal, _DR, _DC, out)
        if k < 0:
            raise RuntimeError("D* Lite path extraction failed: g is not a valid cost-to-goal")
        flat = out[:k]
        path = np.stack([flat // self._cols, flat % self._cols], axis=1)
        return DStarResult(path, cost, self.expanded_last)

    def update_cells(self, cells_rc: np.ndarray, new_costs: np.ndarray | float) -> None:
        """Set the cost per metre of cells ``cells_rc`` (k, 2) (row, col) to ``new_costs``
        (k,) or a scalar (inf = obstacle). Takes effect at the next ``plan()``."""
        cells = np.asarray(cells_rc, dtype=np.int64).reshape(-1, 2)
        costs = np.broadcast_to(np.asarray(new_costs, dtype=np.float64),
                                (cells.shape[0],)).copy()
        if cells.shape[0] == 0:
            return
        if ((cells[:, 0] < 0) | (cells[:, 0] >= self._rows)
                | (cells[:, 1] < 0) | (cells[:, 1] >= self._cols)).any():
            raise InputError(f"cells_rc must lie inside the {self._rows} x {self._cols} costmap")
        _check_costs("new_costs", costs)
        flat = cells[:, 0] * self._cols + cells[:, 1]
        fin = costs[np.isfinite(costs)]
        if fin.size and fin.min() < self._hcost:
            # A cost below the heuristic's scale would make h inadmissible: search afresh.
            self._cost[flat] = costs
            self._reset()
            return
        _apply_changes(self._cost, self._g, self._rhs, self._hk1, self._hk2, self._hcell,
                       self._hpos, self._hsize, self._rows, self._cols, self._mpp,
                       self._start, self._goal, self._hscale, self._km, flat, costs, _DR, _DC)

    def move_start(self, new_start: tuple[int, int]) -> None:
        """Move the rover to ``new_start`` (any cell); km grows by h(old, new) so queued keys
        stay lower bounds without re-keying the queue."""
        r, c = _check_cell("new_start", new_start, (self._rows, self._cols))
        s = r * self._cols + c
        self._km += float(_h(self._start, s, self._cols, self._hscale))
        self._start = s
