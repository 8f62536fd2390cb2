"""Six plausible bugs that once went unnoticed, each pinned by a test on behaviour (issue 17):
the pass rule without its odometer term, an annealer that never cools, a facade that drops the
rover margin, a field optimiser with an invalid bound, detections inflated by the half-width
instead of the half-diagonal, and a rover map file that is not the plan's rover C-space.

Each oracle here is independent of the code under test: a brute-force dilation, a brute-force
optimum over the field optimiser's own solution space, the rover's footprint read from its
MuJoCo model, the PNG read back from disk.
"""

from __future__ import annotations

import dataclasses
import math

import cv2
import mujoco
import numpy as np
import pytest
from scipy.ndimage import binary_dilation

from planner.config import BandConfig, LanderConfig, MissionConfig, RoverConfig, SAConfig
from planner.core.frames import GridFrame
from planner.cspace import rover_cspace
from planner.mission import plan_on_map, planning_space, site_from_masks
from planner.objective import make_objective
from planner.optimize.field import field_optimum
from planner.optimize.problem import evaluate_path
from planner.optimize.sa import anneal
from planner.plan_io import save_plan
from planner.search.field import distance_field
from sim.arena import Rocks
from sim.assets import model_path
from sim.episode import Mission, MissionInputs
from sim.report import mission_passed

N, MPP = 160, 1.0


def _masks(seed: int = 3) -> tuple[GridFrame, np.ndarray, np.ndarray]:
    """A 160 m site: a 14 m pit at the centre, scattered hazard discs and one long wall."""
    rng = np.random.default_rng(seed)
    frame = GridFrame((N, N), MPP)
    rr, cc = np.mgrid[:N, :N]
    pit = np.hypot(rr - N / 2, cc - N / 2) <= 7.0
    haz = np.zeros((N, N), bool)
    for r, c, rad in zip(rng.integers(5, N - 5, 40), rng.integers(5, N - 5, 40),
                         rng.uniform(1.0, 3.5, 40), strict=True):
        if math.hypot(r - N / 2, c - N / 2) > 20:
            haz |= np.hypot(rr - r, cc - c) <= rad
    haz[30:34, 20:70] = True
    return frame, haz, pit


def _cfg(margin_m: float = 0.5, **kw) -> MissionConfig:
    return MissionConfig(requirement_m=70.0, lander=LanderConfig(6.0),
                         band=BandConfig(30.0, 70.0, 600),
                         rover=RoverConfig(width_m=1.0, margin_m=margin_m, goal_standoff_m=4.0),
                         **kw)


@pytest.fixture(scope="module")
def site():
    frame, haz, pit = _masks()
    return site_from_masks(frame, haz, pit, source="test")


@pytest.fixture(scope="module")
def plan(site):
    return plan_on_map(site, _cfg(), seed=1)


# ---- 1. the pass rule --------------------------------------------------------------------
def test_a_short_drive_to_the_goal_is_no_pass():
    # The figures of the bug report: a 77.4 m drive against 550 m reached the goal.
    assert not mission_passed(True, 77.4, 550.0, 0)
    assert mission_passed(True, 550.0, 550.0, 0)
    assert not mission_passed(True, 549.99, 550.0, 0)
    # (the real drive that reaches its goal short of the requirement: tests/test_verdicts.py)


# ---- 2. the annealer cools -----------------------------------------------------------------
def _uphill(trace: list[dict], first_energy: float) -> tuple[np.ndarray, np.ndarray]:
    """Per iteration: was the candidate worse than the current state, and was it accepted."""
    prev = np.array([first_energy] + [t["current_energy"] for t in trace[:-1]])
    cand = np.array([t["candidate_energy"] for t in trace])
    acc = np.array([t["accepted"] for t in trace])
    up = np.isfinite(prev) & np.isfinite(cand) & (cand > prev)
    return up, acc


def test_the_annealer_accepts_fewer_uphill_moves_as_it_cools(site):
    """Metropolis at the current temperature: with T falling 0.95x per step, uphill moves are
    accepted often early and almost never late. At T0 throughout (a schedule that never
    cools) the late rate stays at the early one."""
    ps = planning_space(site, _cfg(), seed=1)
    cfg = SAConfig(iterations=240, t0_m=20.0, cooling=0.95, step_m=40.0, min_step_m=3.0)
    early_up = early_acc = late_up = late_acc = 0
    for seed in range(4):
        res = anneal(ps.space.problem(), cfg, seed=seed)
        first = res.trace[0]["current_energy"] if not res.trace[0]["accepted"] else math.inf
        up, acc = _uphill(res.trace, first)
        k = len(res.trace) // 3
        early_up += up[:k].sum()
        early_acc += (up & acc)[:k].sum()
        late_up += up[-k:].sum()
        late_acc += (up & acc)[-k:].sum()
        temps = np.array([t["temperature_m"] for t in res.trace])
        np.testing.assert_allclose(temps, cfg.t0_m * cfg.cooling ** np.arange(len(temps)))
    assert early_up >= 20 and late_up >= 20, (early_up, late_up)
    # At T = 20 m uphill steps of metres pass often; below 0.1 m (after
    # iteration ~100) a 1 m step passes with probability e^-10.
    assert early_acc / early_up > 0.15, (early_acc, early_up)
    assert late_acc / late_up < min(0.05, 0.25 * early_acc / early_up), (late_acc, late_up)


def test_the_annealers_proposals_shrink_with_the_temperature_and_never_stay_put(site):
    """The step's spread is step_m x T / T0, floored at min_step_m, and a proposal is always
    another start (the nearest one to a Gaussian step that is not the current)."""
    ps = planning_space(site, _cfg(), seed=1)
    cfg = SAConfig(iterations=150, t0_m=20.0, cooling=0.95, step_m=40.0, min_step_m=3.0)
    res = anneal(ps.space.problem(), cfg, seed=2)
    temps = np.array([t["temperature_m"] for t in res.trace])
    sigma = np.array([t["step_sigma_m"] for t in res.trace])
    np.testing.assert_allclose(sigma, np.maximum(cfg.step_m * temps / cfg.t0_m, cfg.min_step_m))
    assert sigma[0] == pytest.approx(40.0) and sigma[-1] == pytest.approx(3.0)
    for prev, t in zip(res.trace[:-1], res.trace[1:], strict=True):
        assert t["candidate"] != prev["current"]


# ---- 3. the rover C-space grows with the margin through the facade --------------------------
def _dilated(occ: np.ndarray, half_m: float, mpp: float) -> np.ndarray:
    """Brute force: every cell whose centre is within Chebyshev ``half_m`` (strictly) of an
    occupied cell's centre: a square of 2k+1 cells with k the largest integer below half_m."""
    k = math.ceil(half_m / mpp - 1e-9) - 1
    return binary_dilation(occ, np.ones((2 * k + 1, 2 * k + 1), bool)) if k >= 0 else occ


@pytest.mark.parametrize("margin_m", [0.0, 1.0, 2.0])
def test_the_plans_rover_cspace_is_the_footprint_plus_margin(site, margin_m):
    ps = planning_space(site, _cfg(margin_m), seed=1)
    want = _dilated(site.occupancy, (MPP + 1.0) / 2.0 + margin_m, MPP)
    np.testing.assert_array_equal(ps.rover_obstacle, want)


def test_a_wider_margin_blocks_more_cells_in_the_plan(site, plan):
    wide = plan_on_map(site, _cfg(2.0), seed=1)
    assert (wide.rover_obstacle >= plan.rover_obstacle).all()
    assert wide.rover_obstacle.sum() > 1.3 * plan.rover_obstacle.sum()
    # the route keeps the wider clearance: no path cell within 2 m + half the rover of a hazard
    path = wide.best.path_rc
    assert not _dilated(site.occupancy, 1.0 + 2.0, MPP)[path[:, 0], path[:, 1]].any()


# ---- 4. the field optimiser is exact over its own solution space ----------------------------
def _brute_force(costmap, obstacle, mpp, starts, goals, objective, simplify_cost=None):
    """Every start with the rim goal its shortest path reaches, each path scored: the least
    energy (zero slack: no bound, no early stop)."""
    fld = distance_field(costmap, mpp, goals)
    best = math.inf
    for i, (r, c) in enumerate(starts):
        if not np.isfinite(fld.dist_m[r, c]):
            continue
        path = fld.path_from((int(r), int(c)))
        g = goals[fld.source_index[r, c]]
        ev = evaluate_path(i, (int(r), int(c)), (int(g[0]), int(g[1])), path,
                           float(fld.dist_m[r, c]), obstacle, mpp, objective,
                           costmap=simplify_cost)
        best = min(best, ev.energy)
    return best


def _small_map(seed: int):
    rng = np.random.default_rng(seed)
    n = 48
    occ = rng.random((n, n)) < 0.05
    occ = binary_dilation(occ, np.ones((2, 2), bool))
    rr, cc = np.mgrid[:n, :n]
    d = np.hypot(rr - n / 2, cc - n / 2)
    occ[d < 4] = True
    obstacle = rover_cspace(occ, 1.0, 1.0, 0.0)
    goals = np.argwhere((d >= 5) & (d < 6) & ~obstacle)
    free = np.argwhere(~obstacle & (d > 10))
    starts = free[rng.choice(len(free), 60, replace=False)]
    cost = np.where(obstacle, np.inf, 1.0).astype(np.float32)
    return cost, obstacle, starts, goals


@pytest.mark.parametrize("seed", range(6))
def test_field_optimum_equals_brute_force_over_its_own_space(seed):
    cost, obstacle, starts, goals = _small_map(seed)
    for name, req in (("deviation", 14.0), ("at-least", 14.0), ("deviation", 21.5),
                      ("at-least", 3.0)):
        obj = make_objective(name, req, 0.5)
        res, _ = field_optimum(cost, obstacle, 1.0, starts, goals, obj)
        want = _brute_force(cost, obstacle, 1.0, starts, goals, obj)
        assert res.best is not None
        assert res.best.energy == pytest.approx(want, abs=1e-9), (name, req)


@pytest.mark.parametrize("seed", range(4))
def test_field_optimum_at_half_a_metre_a_pixel_equals_brute_force(seed):
    """The bounds are in metres: at 0.5 m/px a bound left in pixels prunes the optimum."""
    cost, obstacle, starts, goals = _small_map(seed)
    for name, req in (("deviation", 7.0), ("at-least", 7.0), ("deviation", 10.7),
                      ("at-least", 12.0)):
        obj = make_objective(name, req, 0.25)
        for simplify in (None, cost):
            res, _ = field_optimum(cost, obstacle, 0.5, starts, goals, obj, simplify_cost=simplify)
            want = _brute_force(cost, obstacle, 0.5, starts, goals, obj, simplify_cost=simplify)
            assert res.best.energy == pytest.approx(want, abs=1e-9), (name, req)


@pytest.mark.parametrize("seed", range(4))
def test_field_optimum_on_cost_layers_equals_brute_force(seed):
    """With terrain cost layers the field's value is a cost, not a length: the optimiser
    bounds by the walked grid length and must still find the brute force's optimum."""
    cost, obstacle, starts, goals = _small_map(seed)
    rng = np.random.default_rng(100 + seed)
    # a smooth cost field of 1-3 per metre, as slope layers give
    bumps = binary_dilation(rng.random(cost.shape) < 0.03, np.ones((5, 5), bool))
    layered = np.where(obstacle, np.inf, 1.0 + 2.0 * bumps).astype(np.float32)
    for name, req in (("deviation", 14.0), ("at-least", 14.0), ("deviation", 21.5),
                      ("at-least", 30.0)):
        obj = make_objective(name, req, 0.5)
        res, _ = field_optimum(layered, obstacle, 1.0, starts, goals, obj,
                               simplify_cost=layered)
        want = _brute_force(layered, obstacle, 1.0, starts, goals, obj, simplify_cost=layered)
        assert res.best is not None
        assert res.best.energy == pytest.approx(want, abs=1e-9), (name, req)
        # the scored length is the drivable polyline's, never the path's cost
        assert res.best.polyline_length_m <= res.best.grid_length_m + 1e-9
        assert res.best.cost_m >= res.best.grid_length_m - 1e-9


# ---- 5. onboard detections are inflated by the half-diagonal --------------------------------
def _footprint_half_diagonal_m() -> float:
    """The farthest corner of any rover geom's box from the chassis centre, in plan view, read
    from the MuJoCo model at rest (an independent reading of models/rover.xml)."""
    m = mujoco.MjModel.from_xml_path(str(model_path("rover.xml")))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    chassis = m.body("chassis").id
    centre = d.xpos[chassis]
    far = 0.0
    for g in range(m.ngeom):
        if m.geom_bodyid[g] == 0:
            continue
        c, h = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1)
                            for sz in (-1, 1)]) * h + c
        world = corners @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
        far = max(far, float(np.hypot(*(world[:, :2] - centre[:2]).T).max()))
    return far


def test_detections_guard_every_cell_the_rovers_corners_can_reach():
    """A hazard point on the rover's global map: cells whose centre is within the half-width
    (plus margins) are blocked, and every cell out to the half-diagonal plus the plan's margin
    costs more than before (blocked or dearer: Nav2's inscribed and circumscribed radii); the
    local planner checks the footprint whose corner is that half-diagonal."""
    half_diag = _footprint_half_diagonal_m()
    assert half_diag > 0.6  # the body is ~1.0 x 0.96 m: its half-width alone is < 0.5 m
    frame = GridFrame((60, 80), 0.25)
    route = np.array([[-8.0, 0.0], [8.0, 0.0]])
    inputs = MissionInputs(frame=frame, elevation_m=np.zeros(frame.shape, np.float32),
                           rocks=_no_rocks(), rover_obstacle=np.zeros(frame.shape, bool),
                           waypoints_m=route, requirement_m=10.0, margin_m=0.3)
    m = Mission(inputs, hidden_rocks=0)
    fp = m.footprint
    assert math.hypot(fp.half_length_m, fp.half_width_m) >= half_diag - 1e-9
    before = m.perception.costmap()
    point = np.array([[2.125, 1.125, 0.2]])  # a cell centre: the discs are about it
    m.perception.ingest(point)
    after = m.perception.costmap()
    xy = frame.px_to_m(np.stack(np.meshgrid(np.arange(frame.cols), np.arange(frame.rows)),
                                -1).reshape(-1, 2).astype(np.float64)).reshape(*frame.shape, 2)
    d = np.hypot(xy[..., 0] - 2.125, xy[..., 1] - 1.125)
    guarded = d <= half_diag + 0.3
    assert guarded.sum() > 20 and (after[guarded] > before[guarded]).all()
    assert np.isinf(after[d <= fp.half_width_m]).all()


def _no_rocks() -> Rocks:
    z = np.zeros(0)
    return Rocks(z, z, z, z)


# ---- 6. the rover map file is the plan's rover C-space --------------------------------------
def test_rover_map_file_is_the_plans_rover_cspace(site, plan, tmp_path):
    paths = save_plan(plan, tmp_path)
    png = cv2.imread(str(paths["rover_map"]), cv2.IMREAD_UNCHANGED)
    assert png is not None and png.shape == site.occupancy.shape
    want = _dilated(site.occupancy, (MPP + 1.0) / 2.0 + 0.5, MPP)
    np.testing.assert_array_equal(png > 127, want)
    assert want.sum() > site.occupancy.sum() * 1.2  # not the raw hazard mask


# ---- the objectives' defaults and boundaries (found by bench/mutation.py) -------------------
def test_an_objective_without_a_margin_targets_the_requirement_itself():
    from planner.objective import SHORT_PENALTY_M, Objective

    assert Objective("at-least", 100.0).target_m == 100.0
    obj = make_objective("at-least", 100.0)
    assert obj.target_m == 100.0 and obj.energy(100.0) == 0.0 and obj.meets_requirement(100.0)
    assert obj.energy(99.0) == SHORT_PENALTY_M + 1.0 and not obj.meets_requirement(99.0)
    assert make_objective("deviation", 100.0, 7.0).target_m == 100.0  # margin: at-least only
    # no view asked for by default: a goal that sees nothing still meets a long-enough plan
    assert obj.meets_requirement(120.0, view=0.0)
    assert Objective("at-least", 100.0).meets_requirement(120.0, view=0.0)
    assert not make_objective("at-least", 100.0, min_view=0.5).meets_requirement(120.0, 0.4)
    with pytest.raises(dataclasses.FrozenInstanceError):
        obj.requirement_m = 1.0  # a plan's objective is fixed with it (and hashable)
    assert hash(obj) == hash(make_objective("at-least", 100.0))


def test_a_short_plans_energy_is_its_shortfall_plus_ten_kilometres():
    # In metres, not through SHORT_PENALTY_M: a short plan's energy is what the plan file and
    # the summary report, so the penalty's size is part of the answer, not only its order.
    obj = make_objective("at-least", 100.0, 5.0)
    assert obj.energy(104.0) == pytest.approx(10_001.0)
    assert obj.energy(90.0) == pytest.approx(10_015.0)
    assert obj.energy(105.0) == 0.0 and obj.energy(10_000.0) == pytest.approx(9_895.0)


# ---- the annealer's successor and seed (found by bench/mutation.py) -------------------------
def _open_problem(mpp: float):
    from planner.optimize.problem import PairProblem

    n = 80
    cost = np.ones((n, n), np.float32)
    rr, cc = np.mgrid[10:70, 10:70]
    starts = np.stack([rr.ravel(), cc.ravel()], 1).astype(np.int64)
    goals = np.tile(np.array([[75, 40]], np.int64), (len(starts), 1))
    obj = make_objective("deviation", 30.0 * mpp)
    return PairProblem(cost, np.zeros((n, n), bool), mpp, starts, goals, obj)


def test_the_annealers_steps_are_drawn_in_metres():
    """With T0 tiny the step is ``min_step_m`` throughout: the candidate lies a Gaussian
    distance of that many metres from the current start (median 1.18 sigma), whatever the
    pixel scale."""
    for mpp in (0.5, 2.0):
        p = _open_problem(mpp)
        res = anneal(p, SAConfig(iterations=120, t0_m=1e-6, step_m=1.0, min_step_m=4.0),
                     seed=3)
        cur = [res.trace[0]["current"]] + [t["current"] for t in res.trace[:-1]]
        step_m = np.hypot(*(p.starts_rc[[t["candidate"] for t in res.trace]]
                            - p.starts_rc[cur]).T) * mpp
        assert 0.7 * 4.0 < np.median(step_m) < 1.7 * 4.0, (mpp, np.median(step_m))


def test_the_annealers_default_seed_is_zero(site):
    ps = planning_space(site, _cfg(), seed=1)
    cfg = SAConfig(iterations=30)
    a = anneal(ps.space.problem(), cfg)
    b = anneal(ps.space.problem(), cfg, seed=0)
    assert [t["candidate"] for t in a.trace] == [t["candidate"] for t in b.trace]


def test_the_annealer_on_no_starts_evaluates_nothing(site):
    from planner.optimize import sa

    p = _open_problem(1.0)
    p.starts_rc, p.goals_rc = p.starts_rc[:0], p.goals_rc[:0]
    res = anneal(p, SAConfig(iterations=10))
    assert res.best is None and res.evaluations == 0 and p.queries == 0
    # the registry's entry seeds with 0 unless told otherwise
    ps = planning_space(site, _cfg(optimizer="sa"), seed=1)
    cfg = _cfg(optimizer="sa", sa=SAConfig(iterations=20))
    a, b = sa.optimize(ps.space, cfg), sa.optimize(ps.space, cfg, 0)
    assert [t["candidate"] for t in a.trace] == [t["candidate"] for t in b.trace]
    assert len(a.trace) == 20
