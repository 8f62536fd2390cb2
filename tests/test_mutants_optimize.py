"""The optimisers' contracts a user's answer rests on, each found missing by bench/mutation.py:
which paths the field optimiser's bound lets it skip, how every optimiser breaks a tie between
equal plans, the annealer's proposals, its search for a reachable start and its single-start
case, and which optimiser shows progress.

The oracles are independent of the code under test: bounds recomputed from the extracted path
(not the optimiser's walk), the least energy by brute force, ties built from mirror-image plans.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.ndimage import binary_dilation
from test_mutants import _brute_force, _open_problem, _small_map

from planner.config import MissionConfig, SAConfig
from planner.objective import make_objective
from planner.optimize import exhaustive as exhaustive_mod
from planner.optimize.exhaustive import exhaustive
from planner.optimize.field import _path_lengths, field_optimum
from planner.optimize.problem import PairProblem
from planner.optimize.sa import anneal
from planner.optimize.space import SolutionSpace
from planner.search.field import distance_field


def _grid_length_cells(path: np.ndarray) -> float:
    """Length of an 8-connected grid path in cells, step by step."""
    return float(np.hypot(*np.diff(path, axis=0).T.astype(np.float64)).sum())


def _layered(cost: np.ndarray, obstacle: np.ndarray, seed: int) -> np.ndarray:
    """Cost layers of 1-3 per metre in smooth patches, as slope layers give."""
    bumps = binary_dilation(np.random.default_rng(100 + seed).random(cost.shape) < 0.03,
                            np.ones((5, 5), bool))
    return np.where(obstacle, np.inf, 1.0 + 2.0 * bumps).astype(np.float32)


# ---- the field optimiser's bound ----------------------------------------------------------
def test_the_bounds_walk_measures_the_path_the_field_extracts():
    """On cost layers the upper bound of a start's polyline length is the grid length of its
    field path (the field's value is a cost there). Every reachable cell, including cells whose
    path ends at the corner cell 0 and the sources themselves (length 0)."""
    cost, obstacle, _, goals = _small_map(1)
    layered = _layered(cost, obstacle, 1)
    goals = np.vstack([[[0, 0], [0, 47]], goals])  # corner rim cells: flat index 0 and a row end
    fld = distance_field(layered, 1.0, goals)
    cols = fld.shape[1]
    cells = np.argwhere(np.isfinite(fld.dist_m))
    flat = (cells[:, 0] * cols + cells[:, 1]).astype(np.int64)
    got = _path_lengths(fld.next_hop.ravel(), flat, np.int64(cols))
    want = np.array([_grid_length_cells(fld.path_from(c)) for c in cells])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    assert (got == 0).sum() == len(np.unique(goals[np.isfinite(layered[goals[:, 0], goals[:, 1]])],
                                             axis=0))
    near_corner = fld.source_index[cells[:, 0], cells[:, 1]] == 0
    assert near_corner.sum() > 10 and want[near_corner].max() > 5  # paths into cell 0 walked


def _bounds(fld, starts, goals, mpp, objective):
    """The least energy any polyline of each start can have: its length lies between the
    straight line to the rim cell its path reaches and the path's grid length, and both
    objectives fall towards their target and rise beyond it, so the least is at the target
    clipped into that interval. Recomputed from the extracted path."""
    lb = np.full(len(starts), np.inf)
    for i, (r, c) in enumerate(starts):
        path = fld.path_from((int(r), int(c)))
        if path is None:
            continue
        g = goals[fld.source_index[r, c]]
        lo = math.hypot(r - g[0], c - g[1]) * mpp
        hi = _grid_length_cells(path) * mpp
        lb[i] = objective.energy(min(max(objective.target_m, lo), hi))
    return lb


@pytest.mark.parametrize("seed", range(3))
def test_the_field_scores_exactly_the_starts_its_bound_cannot_rule_out(seed):
    """The field optimiser's cost is the paths it extracts and scores (``evaluations``), and
    its promise is to skip only starts whose bound proves they cannot beat the optimum: it must
    score every start whose bound is below the optimum and none whose bound is above it (those
    equal to it may go either way). Fewer means an invalid bound (a missed optimum on another
    map), more a loose one: the cost the bound exists to save. At 1 and 0.5 m/px, with and
    without cost layers."""
    cost, obstacle, starts, goals = _small_map(seed)
    layered = _layered(cost, obstacle, seed)
    pruned = 0
    for mpp, req in ((1.0, 14.0), (1.0, 21.5), (0.5, 7.0), (0.5, 10.7)):
        for name in ("deviation", "at-least"):
            obj = make_objective(name, req, 0.5 * mpp)
            for cmap, simplify in ((cost, None), (layered, layered)):
                res, _ = field_optimum(cmap, obstacle, mpp, starts, goals, obj,
                                       simplify_cost=simplify)
                best = _brute_force(cmap, obstacle, mpp, starts, goals, obj, simplify)
                lb = _bounds(distance_field(cmap, mpp, goals), starts, goals, mpp, obj)
                assert res.best.energy == pytest.approx(best, abs=1e-9)
                must = int((lb < best - 1e-9).sum())
                may = int((lb <= best + 1e-9).sum())
                assert must <= res.evaluations <= may, (mpp, name, simplify is None)
                pruned += np.isfinite(lb).sum() - res.evaluations
    assert pruned > 100  # the bound does prune here: the count is not trivially "all"


def test_the_field_names_the_rim_goal_its_path_reaches():
    """The plan's goal is the rim cell its path ends on (the rover drives to it)."""
    off_diagonal = 0
    for seed in range(3):
        cost, obstacle, starts, goals = _small_map(seed)
        for name, req in (("deviation", 14.0), ("at-least", 21.5)):
            res, _ = field_optimum(cost, obstacle, 1.0, starts, goals,
                                   make_objective(name, req, 0.5))
            b = res.best
            assert b.start_rc == tuple(b.path_rc[0]) and b.goal_rc == tuple(b.path_rc[-1])
            assert b.goal_rc in {tuple(g) for g in goals.tolist()}
            off_diagonal += b.goal_rc[0] != b.goal_rc[1]
    assert off_diagonal >= 3  # (row and column told apart)


# ---- ties between equal plans -------------------------------------------------------------
OPEN = np.ones((21, 21), np.float32)
FREE = np.zeros((21, 21), bool)
CENTRE = np.array([[10, 10]], np.int64)
# Straight 7 m routes to the centre (a polyline as long as its bound) and mirror-image 3 x 7
# routes (a straight polyline of sqrt 58 m, shorter than the grid path): ties by symmetry.
STRAIGHT = np.array([[10, 3], [3, 10], [10, 17], [17, 10]], np.int64)
BENT = np.array([[7, 3], [13, 17], [13, 3], [7, 17]], np.int64)
FAR = np.array([[0, 0], [20, 1], [1, 19]], np.int64)


def _energies(starts, objective):
    p = PairProblem(OPEN, FREE, 1.0, starts, np.repeat(CENTRE, len(starts), 0), objective)
    return [p.evaluate(i).energy for i in range(len(starts))]


@pytest.mark.parametrize("roll", range(4))
def test_equal_plans_the_field_keeps_the_first_by_bound_then_by_the_callers_order(roll):
    """Among plans of equal energy the field optimiser returns the first in the order of its
    bounds, then the caller's order; a start whose bound only equals the best found is never
    scored (exactly one path here, where four tie with bounds equal to their energy)."""
    straight = np.roll(STRAIGHT, roll, axis=0)
    obj = make_objective("deviation", 7.0)
    starts = np.vstack([straight, FAR])
    assert len(set(_energies(starts[:4], obj))) == 1
    res, _ = field_optimum(OPEN, FREE, 1.0, starts, CENTRE, obj)
    assert res.best.start_index == 0 and res.best.energy == 0.0
    assert res.evaluations == 1
    # bounds below the tie's energy: all four are scored, the first is kept
    bent = np.roll(BENT, roll, axis=0)
    obj = make_objective("deviation", 8.0)
    starts = np.vstack([bent, FAR])
    e = _energies(starts[:4], obj)
    assert len(set(e)) == 1 and e[0] == pytest.approx(8.0 - math.sqrt(58.0))
    res, _ = field_optimum(OPEN, FREE, 1.0, starts, CENTRE, obj)
    assert res.best.start_index == 0 and res.evaluations == 4


@pytest.mark.parametrize("roll", range(4))
def test_equal_plans_exhaustive_search_keeps_the_first_start(roll):
    bent = np.roll(BENT, roll, axis=0)
    obj = make_objective("deviation", 8.0)
    p = PairProblem(OPEN, FREE, 1.0, bent, np.repeat(CENTRE, 4, 0), obj)
    res = exhaustive(p, progress=False)
    assert res.best.start_index == 0 and res.evaluations == 4


def test_equal_plans_the_annealer_keeps_the_first_it_visited():
    """The annealer returns the best state it visited; among equals, the earliest: here every
    state ties, so it is the initial state however far the walk goes from it."""
    obj = make_objective("deviation", 8.0)
    p = PairProblem(OPEN, FREE, 1.0, BENT, np.repeat(CENTRE, 4, 0), obj)
    moved_on = 0
    for initial in range(4):
        for seed in range(4):
            res = anneal(p, SAConfig(iterations=12, t0_m=1.0, step_m=8.0, min_step_m=8.0),
                         seed=seed, initial=initial)
            assert all(t["accepted"] for t in res.trace)  # equal energy: every move is taken
            assert res.best.start_index == initial
            moved_on += res.trace[-1]["current"] != initial
    assert moved_on >= 8  # (most walks end elsewhere: the last state is not the answer)


# ---- the annealer's proposals, its initial state, a single start ----------------------------
def test_the_annealers_proposals_are_centred_on_the_current_start():
    """A proposal is the current start plus a zero-mean Gaussian step: from the middle of an
    open grid of starts the mean step over 400 proposals is within 0.35 m of zero on each axis
    (its standard error is 0.1 m)."""
    p = _open_problem(1.0)
    centre = int(np.flatnonzero((p.starts_rc == [40, 40]).all(axis=1))[0])
    steps = []
    for seed in range(50):
        p = _open_problem(1.0)
        res = anneal(p, SAConfig(iterations=8, t0_m=1e-6, step_m=2.0, min_step_m=2.0),
                     seed=seed, initial=centre)
        prev = [centre] + [t["current"] for t in res.trace[:-1]]
        cand = [t["candidate"] for t in res.trace]
        steps.append(p.starts_rc[cand] - p.starts_rc[prev])
    steps = np.concatenate(steps).astype(np.float64)
    assert len(steps) == 400 and np.abs(steps).max() < 15  # never near the grid's edge
    assert np.abs(steps.mean(axis=0)).max() < 0.35, steps.mean(axis=0)
    assert 1.5 < steps.std() < 2.5  # the spread is the step of 2 m


def _walled_problem() -> PairProblem:
    """3600 starts whose common goal is walled in: no start is reachable."""
    p = _open_problem(1.0)
    cost = p.costmap.copy()
    cost[74:77, 39:42] = np.inf
    cost[75, 40] = 1.0
    return PairProblem(cost, p.obstacle, 1.0, p.starts_rc, p.goals_rc, p.objective)


def test_the_annealer_spends_at_most_51_evaluations_looking_for_a_reachable_start():
    """An unreachable initial state gives no energy to anneal from, so the annealer redraws it
    up to 50 times: the cost of a run is its iterations plus at most 51 evaluations (each an A*
    search), and a map with no reachable start costs exactly those and gives no plan."""
    for seed in range(3):
        p = _walled_problem()
        res = anneal(p, SAConfig(iterations=0), seed=seed)
        assert res.best is None
        rng = np.random.default_rng(seed)
        draws = {int(rng.integers(p.size)) for _ in range(51)}
        assert p.queries == len(draws) and len(draws) >= 49


def test_the_annealer_on_a_single_start_returns_it():
    obj = make_objective("deviation", 8.0)
    p = PairProblem(OPEN, FREE, 1.0, BENT[:1], CENTRE, obj)
    res = anneal(p, SAConfig(iterations=5), seed=0)
    assert res.best.start_index == 0 and [t["candidate"] for t in res.trace] == [0] * 5


# ---- progress: the slow optimiser shows it by default, the registry's entries when asked ----
def test_exhaustive_search_shows_progress_unless_told_not(capsys):
    obj = make_objective("deviation", 8.0)
    exhaustive(PairProblem(OPEN, FREE, 1.0, BENT, np.repeat(CENTRE, 4, 0), obj))
    assert "exhaustive A*" in capsys.readouterr().err
    space = SolutionSpace(OPEN, FREE, 1.0, BENT, np.repeat(CENTRE, 4, 0), CENTRE, obj)
    res = exhaustive_mod.optimize(space, MissionConfig())
    assert res.best.start_index == 0 and capsys.readouterr().err == ""
    exhaustive_mod.optimize(space, MissionConfig(), progress=True)
    assert "exhaustive A*" in capsys.readouterr().err
