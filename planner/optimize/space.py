"""The solution space the optimisers share: viable starts (the LZ candidates' cells), each with
its Euclidean-nearest rim goal (the paper's KNN, k = 1), every rim goal (for the field
optimiser, which pairs each start with its path-nearest one instead), the rover costmap and
C-space obstacle, the pixel scale and the objective. Built by one function, ``build_space``,
from the planner's stages or from any caller's maps (a truth arm, a study)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from planner.core.errors import InputError
from planner.goals import nearest_goals
from planner.objective import Objective
from planner.optimize.problem import PairProblem
from planner.search.astar import AStarPlanner


@dataclass(frozen=True)
class SolutionSpace:
    """Start ``i`` is ``starts_rc[i]`` paired with ``goals_rc[i]``; cells are ``(row, col)``."""

    costmap: np.ndarray  # float32 cost per metre, inf = impassable
    obstacle: np.ndarray  # bool rover C-space obstacle (line-of-sight simplification)
    mpp: float
    starts_rc: np.ndarray  # (n, 2) int64 viable starts
    goals_rc: np.ndarray  # (n, 2) int64 the KNN rim goal of each start
    rim_goals_rc: np.ndarray  # (G, 2) int64 every rim goal site
    objective: Objective
    cost_layers: bool = False  # finite costs differ: waypoints must respect them too

    @property
    def size(self) -> int:
        return len(self.starts_rc)

    @property
    def simplify_cost(self) -> np.ndarray | None:
        """The costmap for the waypoint simplification when it has cost layers, else None
        (then free is enough: ``planner.waypoints``)."""
        return self.costmap if self.cost_layers else None

    def with_objective(self, objective: Objective) -> SolutionSpace:
        """The same space scored by another objective (the lengths do not change)."""
        return dataclasses.replace(self, objective=objective)

    def problem(self, objective: Objective | None = None,
                planner: AStarPlanner | None = None) -> PairProblem:
        """A fresh memoised A* evaluation of this space's pairs (``planner``: share the A*
        buffers of another problem on the same costmap)."""
        return PairProblem(self.costmap, self.obstacle, self.mpp, self.starts_rc, self.goals_rc,
                           objective or self.objective, self.simplify_cost, _planner=planner)


def start_cells(viable_px: np.ndarray) -> np.ndarray:
    """Grid cells ``(row, col)`` of LZ centres given as pixel ``(col, row)`` (rounded)."""
    return np.rint(np.asarray(viable_px, dtype=np.float64).reshape(-1, 2)[:, ::-1]).astype(
        np.int64)


def build_space(costmap: np.ndarray, obstacle: np.ndarray, mpp: float, viable_px: np.ndarray,
                rim_goals_rc: np.ndarray, objective: Objective) -> SolutionSpace:
    """The solution space of viable LZ centres ``viable_px`` (``(n, 2)`` pixel ``(col, row)``)
    and rim goal sites ``rim_goals_rc``: each start with its Euclidean-nearest goal."""
    cost = np.asarray(costmap)
    obs = np.asarray(obstacle, dtype=bool)
    if cost.ndim != 2 or obs.shape != cost.shape:
        raise InputError(f"solution space: costmap {cost.shape} and obstacle {obs.shape} must "
                         f"be 2-D of one shape")
    rim = np.asarray(rim_goals_rc, dtype=np.int64).reshape(-1, 2)
    if len(rim) == 0:
        raise InputError("solution space: no rim goal site")
    starts = start_cells(viable_px)
    for name, cells in (("start", starts), ("rim goal", rim)):
        if len(cells) and (cells.min() < 0 or (cells >= np.array(cost.shape)).any()):
            raise InputError(f"solution space: a {name} cell lies outside the {cost.shape} grid")
    gi, _ = nearest_goals(starts, rim) if len(starts) else (np.zeros(0, np.int64), None)
    finite = cost[np.isfinite(cost)]
    layered = bool(finite.size and float(finite.max()) > float(finite.min()))
    return SolutionSpace(cost, obs, float(mpp), starts, rim[gi], rim, objective, layered)
