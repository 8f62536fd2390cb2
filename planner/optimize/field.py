"""The field optimiser: one multi-source shortest-path pass from every rim goal gives each cell
its path length to the rim (and which rim cell it reaches), hence, for every viable start at
once, its shortest route to the rim: the pairing the paper approximates by the Euclidean-nearest
rim cell, without the approximation.

Its solution space is therefore "each start with its path-nearest rim goal", not the paper's
"each start with its Euclidean-nearest goal". For an objective that prefers shorter routes the
two coincide or field wins; for a target length (deviation, at-least) field can trail the
exhaustive optimum of the paper's space by a cell or two of polyline length, and usually beats
it (the tests bound the gap).

Lengths are scored along the waypoint polyline, which only a path extraction gives. A branch and
bound keeps that cheap and exact: the polyline length lies between the straight-line distance
of its endpoints and the grid length, so the lowest possible energy of a start is known before
its path is extracted; starts are expanded in order of that bound until it exceeds the best
energy found.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numba as nb
import numpy as np

from planner.objective import Objective
from planner.optimize.problem import evaluate_path
from planner.optimize.result import OptimizerResult
from planner.search.field import distance_field

if TYPE_CHECKING:
    from planner.config import MissionConfig
    from planner.optimize.space import SolutionSpace


def _energy_vec(obj: Objective, length: np.ndarray) -> np.ndarray:
    return np.array([obj.energy(float(x)) for x in length])


@nb.njit(cache=True)  # no mutate: the on-disk compile cache changes load time, not results
def _path_lengths(next_hop, starts, cols):  # pragma: no cover - compiled
    """Grid length (cells) of the field's path from each flat start to its source: a walk
    along ``next_hop`` (-1 at a source). On a map with cost layers the field's distance is a
    cost, a loose bound on the length; the walk gives the length itself."""
    out = np.empty(starts.size, dtype=np.float64)
    for i in range(starts.size):
        v = starts[i]
        total = 0.0
        # A path has fewer hops than the grid has cells: the bound only stops a corrupt
        # (cyclic) array from hanging the walk, as in planner.search's parent walks.
        for _ in range(next_hop.size):
            u = next_hop[v]
            if u < 0:
                break
            d = abs(u - v)
            total += 1.0 if d == 1 or d == cols else math.sqrt(2.0)
            v = u
        out[i] = total
    return out


def field_optimum(costmap: np.ndarray, obstacle: np.ndarray, mpp: float, starts_rc: np.ndarray,
                  goals_rc: np.ndarray, objective: Objective,
                  simplify_cost: np.ndarray | None = None) -> tuple[OptimizerResult, object]:
    """Best start (and the rim goal its least-cost path reaches). Returns the result and the
    field (exact at the starts and on their paths only). ``simplify_cost``: the costmap, when
    the waypoints must respect its costs."""
    s = np.asarray(starts_rc, dtype=np.int64)
    # Only the starts' values and their paths are read: the search may stop once they are final.
    fld = distance_field(costmap, mpp, goals_rc, targets_rc=s)
    grid_d = fld.dist_m[s[:, 0], s[:, 1]].astype(np.float64)
    src = fld.source_index[s[:, 0], s[:, 1]]
    reach = np.isfinite(grid_d) & (src >= 0)
    # The field's value is the path's *cost*; with cost layers its grid length (the polyline's
    # upper bound) is shorter: walk the paths of the reachable starts for it.
    hi_len = grid_d.copy()
    if simplify_cost is not None:
        flat = (s[reach, 0] * fld.shape[1] + s[reach, 1]).astype(np.int64)
        hi_len[reach] = _path_lengths(fld.next_hop.ravel(), flat, np.int64(fld.shape[1])) * mpp
    eucl = np.full(len(s), np.inf)
    g = goals_rc[np.clip(src, 0, None)]
    eucl[reach] = np.hypot(*(s[reach] - g[reach]).T.astype(np.float64)) * mpp
    target = objective.target_m
    lb = np.full(len(s), np.inf)
    idx = np.flatnonzero(reach)
    lo, hi = eucl[idx], hi_len[idx]
    mid = np.clip(target, lo, hi)
    lb[idx] = np.minimum(np.minimum(_energy_vec(objective, lo), _energy_vec(objective, hi)),
                         _energy_vec(objective, mid))
    order = idx[np.argsort(lb[idx], kind="stable")]
    best = None
    evaluated = 0
    for i in order:
        if best is not None and lb[i] >= best.energy:
            break  # no remaining start can beat the best: exact optimum
        cell = (int(s[i, 0]), int(s[i, 1]))
        path = fld.path_from(cell)
        goal = (int(goals_rc[src[i], 0]), int(goals_rc[src[i], 1]))
        ev = evaluate_path(int(i), cell, goal, path, float(grid_d[i]), obstacle, mpp, objective,
                           costmap=simplify_cost)
        evaluated += 1
        if ev.reachable and (best is None or ev.energy < best.energy):
            best = ev
    return OptimizerResult("field", best, evaluated), fld


def optimize(space: SolutionSpace, config: MissionConfig,
             seed: int = 0,  # no mutate: never read (the field optimiser is deterministic)
             progress: bool = False,  # no mutate: never read (one pass, nothing to show)
             ) -> OptimizerResult:
    """The registry's entry: the exact optimum over each start and its path-nearest rim goal
    (deterministic: ``seed`` and ``progress`` are unused)."""
    result, _ = field_optimum(space.costmap, space.obstacle, space.mpp, space.starts_rc,
                              space.rim_goals_rc, space.objective, space.simplify_cost)
    return result
