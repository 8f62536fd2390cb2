"""The solution space shared by the optimisers: viable starts, each with its goal, and a
memoised evaluation (A* path -> waypoint polyline -> length -> energy)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from planner.objective import Objective
from planner.search.astar import AStarPlanner
from planner.waypoints import simplify as simplify_path


@dataclass(frozen=True)
class Evaluation:
    """One start-goal pair, planned. Cells are ``(row, col)``; lengths in metres."""

    start_index: int
    start_rc: tuple[int, int]
    goal_rc: tuple[int, int]
    path_rc: np.ndarray | None  # (n, 2) int grid path, start..goal
    polyline_rc: np.ndarray | None  # (m, 2) float waypoints
    grid_length_m: float
    polyline_length_m: float
    cost_m: float  # path cost under the costmap (equals grid length on a unit-cost map)
    energy: float
    expanded: int = 0

    @property
    def reachable(self) -> bool:
        return self.path_rc is not None


def unreachable(index: int, start: tuple[int, int], goal: tuple[int, int],
                expanded: int = 0) -> Evaluation:
    return Evaluation(index, start, goal, None, None, math.inf, math.inf, math.inf, math.inf,
                      expanded)


def evaluate_path(index: int, start: tuple[int, int], goal: tuple[int, int],
                  path_rc: np.ndarray | None, cost_m: float, obstacle: np.ndarray, mpp: float,
                  objective: Objective, expanded: int = 0,
                  costmap: np.ndarray | None = None) -> Evaluation:
    """Turn a grid path into waypoints and score the length the rover will drive. With
    ``costmap`` (a map with cost layers) the waypoints respect its costs too
    (``planner.waypoints.simplify``)."""
    if path_rc is None:
        return unreachable(index, start, goal, expanded)
    wp = simplify_path(path_rc, obstacle, mpp, costmap)
    return Evaluation(index, start, goal, path_rc, wp.polyline, wp.grid_length_m,
                      wp.polyline_length_m, float(cost_m), objective.energy(wp.polyline_length_m),
                      expanded)


@dataclass
class PairProblem:
    """Start ``i`` paired with goal ``goals_rc[i]``; ``evaluate(i)`` runs A* once per pair."""

    costmap: np.ndarray
    obstacle: np.ndarray  # rover C-space obstacle mask, for the line-of-sight simplification
    mpp: float
    starts_rc: np.ndarray  # (n, 2) int
    goals_rc: np.ndarray  # (n, 2) int
    objective: Objective
    simplify_cost: np.ndarray | None = None  # the costmap when it has cost layers
    _planner: AStarPlanner | None = None
    _memo: dict[int, Evaluation] = field(default_factory=dict)
    queries: int = 0

    def __post_init__(self) -> None:
        if self._planner is None:
            self._planner = AStarPlanner(self.costmap, self.mpp)

    @property
    def size(self) -> int:
        return len(self.starts_rc)

    def evaluate(self, i: int) -> Evaluation:
        hit = self._memo.get(i)
        if hit is not None:
            return hit
        start = (int(self.starts_rc[i, 0]), int(self.starts_rc[i, 1]))
        goal = (int(self.goals_rc[i, 0]), int(self.goals_rc[i, 1]))
        res = self._planner.plan(start, goal)
        self.queries += 1
        ev = evaluate_path(i, start, goal, res.path, res.cost_m, self.obstacle, self.mpp,
                           self.objective, int(res.expanded), self.simplify_cost)
        self._memo[i] = ev
        return ev
