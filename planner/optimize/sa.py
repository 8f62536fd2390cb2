"""Simulated annealing over LZ-path-goal combinations (the paper's Alg. 1), done right.

State: a viable start and its nearest rim goal. Energy: the objective of the length of the A*
path between them, along its waypoint polyline (memoised: revisits are free).

Corrections to the paper's pseudocode:
- Alg. 1 lines 8-9 read "if dE > 0 then accept, else accept with probability e^(dT/E)", which
  would climb the energy. Metropolis: always accept an improvement (dE <= 0), accept a worse
  successor with probability exp(-dE / T).
- The schedule "T_i = 0.95^(i-1) T_(i-1)" compounds the exponent; the intended geometric cooling
  is T_i = 0.95 T_(i-1).
- Alg. 1 returns the current state; we return the best state visited (never worse).

Successor: a displacement drawn from an isotropic Gaussian whose standard deviation shrinks with
the temperature (``step_m * T / T0``, at least ``min_step_m``), snapped to the nearest viable start
other than the current one, so early moves roam the band and late ones refine locally.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree

from planner.optimize.problem import PairProblem
from planner.optimize.result import OptimizerResult

if TYPE_CHECKING:
    from planner.config import MissionConfig, SAConfig
    from planner.optimize.space import SolutionSpace


def anneal(problem: PairProblem, cfg: SAConfig, seed: int = 0,
           initial: int | None = None) -> OptimizerResult:
    rng = np.random.default_rng(seed)
    n = problem.size
    if n == 0:
        return OptimizerResult("sa", None, 0)
    pts = problem.starts_rc.astype(np.float64) * problem.mpp  # metres, for the step scale
    tree = cKDTree(pts)

    current = int(rng.integers(n)) if initial is None else int(initial)
    cur = problem.evaluate(current)
    for _ in range(50):  # an unreachable initial state gives no energy to compare against
        if cur.reachable:
            break
        current = int(rng.integers(n))
        cur = problem.evaluate(current)
    best = cur
    trace: list[dict] = []
    paths: list = []
    t = cfg.t0_m
    # Any k >= 2 holds a start that is not the current one; k only orders exact ties (duplicate
    # starts), as cKDTree returns them.
    k_near = min(8, n)  # no mutate(8 -> 9): the same proposal but for the order of exact ties
    for i in range(1, cfg.iterations + 1):
        if i > 1:
            t = cfg.cooling * t
        sigma = max(cfg.step_m * t / cfg.t0_m, cfg.min_step_m)
        target = pts[current] + rng.normal(0.0, sigma, 2)
        _, near = tree.query(target, k=k_near)
        near = np.atleast_1d(near)
        cand = next((int(j) for j in near if int(j) != current), current)  # k <= n: all real
        nxt = problem.evaluate(cand)
        de = nxt.energy - cur.energy
        if math.isinf(cur.energy):
            accept = math.isfinite(nxt.energy)
        elif de <= 0:  # no mutate(<= -> <): dE = 0 accepted either way (u < e^0), a draw later
            accept = True
        else:
            accept = bool(rng.random() < math.exp(-de / t))  # no mutate(< -> <=): P(u = p) ~ 0
        if accept:
            current, cur = cand, nxt
        if cur.energy < best.energy:
            best = cur
        trace.append({
            "iteration": i, "temperature_m": t, "step_sigma_m": sigma,
            "candidate": cand, "candidate_start_rc": list(nxt.start_rc),
            "candidate_goal_rc": list(nxt.goal_rc),
            "candidate_length_m": nxt.polyline_length_m, "candidate_energy": nxt.energy,
            "accepted": accept, "current": current, "current_energy": cur.energy,
            "best_energy": best.energy,
        })
        paths.append(nxt.path_rc)
    return OptimizerResult("sa", best if best.reachable else None, len(problem._memo), trace,
                           paths)


def optimize(space: SolutionSpace, config: MissionConfig, seed: int = 0,
             progress: bool = False,  # no mutate: never read (no bar over the iterations)
             ) -> OptimizerResult:
    """The registry's entry: ``config.sa``'s schedule over each start and its KNN goal."""
    return anneal(space.problem(), config.sa, seed=seed)
