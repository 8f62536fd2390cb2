"""Exhaustive search: A* for every viable start and its nearest rim goal. The true optimum
over the paper's solution space, to judge simulated annealing against."""

from __future__ import annotations

from typing import TYPE_CHECKING

from planner.core.progress import Progress
from planner.optimize.problem import PairProblem
from planner.optimize.result import OptimizerResult

if TYPE_CHECKING:
    from planner.config import MissionConfig
    from planner.optimize.space import SolutionSpace


def exhaustive(problem: PairProblem, progress: bool = True) -> OptimizerResult:
    bar = Progress(problem.size, "exhaustive A*", enabled=progress)
    best = None
    for i in range(problem.size):
        ev = problem.evaluate(i)
        if ev.reachable and (best is None or ev.energy < best.energy):
            best = ev
        bar.update()
    bar.close()
    return OptimizerResult("exhaustive", best, problem.size)


def optimize(space: SolutionSpace, config: MissionConfig,
             seed: int = 0,  # no mutate: never read (exhaustive search is deterministic)
             progress: bool = False) -> OptimizerResult:
    """The registry's entry: every start with its KNN goal (deterministic: ``seed`` unused)."""
    return exhaustive(space.problem(), progress=progress)
