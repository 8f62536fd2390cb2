"""The rover's global map, replanner and goal sites: the costmap as the sum of its layers,
hazards fused with an exact lethal radius and a dearer band, vetoes lifted again, route
conflicts, escape from a blocked cell, D* Lite after each replan agreeing with a fresh A* on
the same map, and retargeting to the rim site nearest by path cost."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.costmap import compose
from planner.onboard.follower import PurePursuit
from planner.onboard.goal_sites import GoalSites
from planner.onboard.perception import Perception, disc_stencil
from planner.onboard.rover_map import HazardLayer, RoverMap, route_bias
from planner.search.astar import astar
from planner.waypoints import segment_free

MPP = 1.0


def grid(rows: int = 61, cols: int = 81) -> GridFrame:
    return GridFrame((rows, cols), MPP, (10.0, -5.0))


def test_grid_round_trip_and_orientation():
    g = grid()
    rc = np.array([[0, 0], [59, 79], [30, 40]])
    assert np.array_equal(g.xy_to_rc(g.rc_to_xy(rc)), rc)
    # Row 0 is north: moving north (y up) decreases the row; east increases the column.
    a = g.xy_to_rc(np.array([10.0, -5.0]))
    assert tuple(g.xy_to_rc(np.array([10.0, -2.0]))) == (a[0] - 3, a[1])
    assert tuple(g.xy_to_rc(np.array([12.0, -5.0]))) == (a[0], a[1] + 2)


def test_hazard_blocks_exactly_the_cells_within_the_radius():
    """A hazard point blocks the cells whose centre lies within ``inflate_m`` of the point
    itself (not of its cell), and makes those out to ``soft_m`` dearer, linearly to 0."""
    g = grid()
    per = Perception(np.zeros(g.shape, bool), g, g.rc_to_xy(np.array([5, 70])), inflate_m=2.2,
                     soft_m=4.0, soft_cost=3.0)
    p = g.rc_to_xy(np.array([30, 20])) + np.array([0.3, -0.2])
    changed = per.ingest(p[None])
    r, c = np.mgrid[:g.shape[0], :g.shape[1]]
    d = np.hypot(*(g.rc_to_xy(np.stack([r, c], -1)) - p).transpose(2, 0, 1))
    assert np.array_equal(per.blocked, d <= 2.2 + 1e-6)
    assert len(changed) == (d <= 4.0 + 1e-6).sum()
    cost = per.costmap()
    band = (d > 2.2 + 1e-6) & (d <= 4.0)
    np.testing.assert_allclose(cost[band], 1.0 + 3.0 * (1.0 - (d[band] - 2.2) / 1.8), rtol=1e-5)
    assert np.all(cost[d > 4.0 + 1e-6] == 1.0)
    # A second point at the same place changes nothing; points off the grid are ignored.
    assert len(per.ingest(p[None])) == 0
    assert len(per.ingest(np.array([[1e4, 1e4, 1.0]]))) == 0
    # A nearer point lowers the distance: cells between get dearer, none cheaper.
    before = per.costmap()
    per.ingest((p + np.array([3.0, 0.0]))[None])
    after = per.costmap()
    assert np.all(after >= before) and (after > before).any()


def test_vetoes_block_and_lift_again():
    """The local planner's vetoes block cells (a conflict on the route ahead) and are lifted
    by ``clear_vetoes``; hazards stay."""
    g = grid()
    a, b = g.rc_to_xy(np.array([30, 5])), g.rc_to_xy(np.array([30, 75]))
    per = Perception(np.zeros(g.shape, bool), g, b, inflate_m=1.0)
    per.set_route(np.stack([a, b]))
    per.ingest(g.rc_to_xy(np.array([[10, 40]])))
    hazard = per.blocked.copy()
    cells = per.veto(g.rc_to_xy(np.array([[30, 40], [30, 41]])))
    assert sorted(map(tuple, cells)) == [(30, 40), (30, 41)]
    assert per.blocked[30, 40] and per.blocked[30, 41]
    assert {tuple(rc) for rc in per.route_conflict(0.0)} == {(30, 40), (30, 41)}
    assert per.clear_vetoes() == 2
    assert np.array_equal(per.blocked, hazard) and np.isfinite(per.costmap()[30, 40])
    res = per.replan(tuple(a))
    ref = astar(per.costmap(), MPP, res.start_rc, per.goal_rc)
    assert res.cost_m == pytest.approx(ref.cost_m, rel=1e-6)


def test_route_conflict_only_ahead_and_only_new_cells():
    g = grid()
    prior = np.zeros(g.shape, bool)
    prior[10, 10] = True  # a prior obstacle on the route is not a conflict (already known)
    a, b = g.rc_to_xy(np.array([30, 5])), g.rc_to_xy(np.array([30, 75]))
    per = Perception(prior, g, b, inflate_m=1.0)
    per.set_route(np.stack([a, b]))
    assert len(per.route_conflict(0.0)) == 0
    # An obstacle 1.5 m beside the route, radius 1.0 m: no conflict.
    side = g.rc_to_xy(np.array([28, 40]))
    per.ingest(side[None])
    assert len(per.ingest(side[None])) == 0
    assert len(per.route_conflict(0.0)) == 0
    # On the route at 40 m along it: a conflict while behind it, none once past.
    on = g.rc_to_xy(np.array([30, 45]))
    per.ingest(on[None])
    hit = per.route_conflict(0.0)
    assert len(hit) > 0 and np.all(hit[:, 0] == 30)
    assert len(per.route_conflict(45.0)) == 0
    # After a new route is set, old blocks are no longer conflicts.
    per.set_route(np.stack([a, b]))
    assert len(per.route_conflict(0.0)) == 0


def test_dstar_replans_match_fresh_astar():
    """A rover walks the current route; rocks appear on it; after every replan the D* Lite
    cost from the rover's cell equals a fresh A* on the same map (1e-6 relative)."""
    rng = np.random.default_rng(3)
    g = GridFrame((70, 90), MPP, (0.0, 0.0))
    prior = rng.random(g.shape) < 0.04
    start_rc, goal_rc = np.array([35, 3]), np.array([35, 86])
    prior[33:38, 0:7] = False
    prior[33:38, 83:90] = False
    per = Perception(prior, g, g.rc_to_xy(goal_rc), inflate_m=1.5)
    pos = g.rc_to_xy(start_rc)
    res = per.replan(tuple(pos))
    assert res.ok
    checked = 0
    for _ in range(6):
        per.set_route(res.polyline_xy_m)
        # Walk 8 cells along the D* path, then drop a rock on the path 6 cells further on.
        path = res.path_rc
        k = min(8, len(path) - 1)
        pos = g.rc_to_xy(path[k])
        rock = path[min(k + 6, len(path) - 1)]
        jitter = rng.uniform(-0.3, 0.3, 2)
        per.ingest((g.rc_to_xy(rock) + jitter)[None])
        pp = PurePursuit(res.polyline_xy_m)
        pp.set_path(res.polyline_xy_m, *pos)
        if len(per.route_conflict(pp.progress_m)) == 0:
            continue
        res = per.replan(tuple(pos))
        assert res.ok
        ref = astar(per.costmap(), MPP, res.start_rc, tuple(int(v) for v in per.goal_rc))
        assert ref.found
        assert res.cost_m == pytest.approx(ref.cost_m, rel=1e-6)
        # The new cell path and polyline avoid every blocked cell.
        assert not per.blocked[res.path_rc[:, 0], res.path_rc[:, 1]].any()
        poly_rc = g.m_to_px(res.polyline_xy_m)[:, ::-1]
        for a, b in itertools.pairwise(poly_rc):
            (r0, c0), (r1, c1) = np.rint(a).astype(int), np.rint(b).astype(int)
            assert segment_free(per.blocked, int(r0), int(c0), int(r1), int(c1))
        assert np.allclose(res.polyline_xy_m[-1], g.rc_to_xy(goal_rc))
        checked += 1
    assert checked >= 4


def test_escape_when_the_rover_cell_is_blocked():
    g = grid()
    goal = g.rc_to_xy(np.array([30, 70]))
    per = Perception(np.zeros(g.shape, bool), g, goal, inflate_m=1.2)
    here = g.rc_to_xy(np.array([30, 20]))
    per.replan(tuple(here))
    per.ingest((here + np.array([0.6, 0.0]))[None])  # a rock right in front of the rover
    assert per.blocked[30, 20]
    res = per.replan(tuple(here))
    assert res.ok and res.escaped
    assert not per.blocked[res.start_rc]
    assert math.dist(res.start_rc, (30, 20)) * MPP <= per.escape_m


def test_no_route_when_walled_in():
    g = grid()
    prior = np.zeros(g.shape, bool)
    prior[:, 50] = True
    per = Perception(prior, g, g.rc_to_xy(np.array([30, 70])), inflate_m=1.0)
    res = per.replan(tuple(g.rc_to_xy(np.array([30, 10]))))
    assert not res.ok and res.polyline_xy_m is None and math.isinf(res.cost_m)


def test_near_detection():
    g = grid()
    per = Perception(np.zeros(g.shape, bool), g, g.rc_to_xy(np.array([30, 70])), inflate_m=1.0)
    p = g.rc_to_xy(np.array([30, 30]))
    assert not per.near_detection(tuple(p), 2.5)
    per.ingest((p + np.array([2.0, 0.0]))[None])
    assert per.near_detection(tuple(p), 2.5)
    assert not per.near_detection(tuple(p), 1.5)


def test_bad_inputs():
    g = grid()
    with pytest.raises(InputError, match=r"rover map"):
        Perception(np.zeros((3, 3), bool), g, np.zeros(2), 1.0)
    with pytest.raises(InputError, match=r"goal"):
        Perception(np.zeros(g.shape, bool), g, np.array([1e5, 0.0]), 1.0)


def test_rock_on_the_goal_moves_the_goal_within_the_slack():
    g = grid()
    goal = g.rc_to_xy(np.array([30, 70]))
    per = Perception(np.zeros(g.shape, bool), g, goal, inflate_m=1.0, goal_slack_m=1.5)
    start = tuple(g.rc_to_xy(np.array([30, 10])))
    assert per.replan(start).ok
    per.ingest((goal + np.array([0.4, 0.0]))[None])  # a rock just east of the goal point
    assert per.blocked[30, 70]
    res = per.replan(start)
    assert res.ok and per.goal_moves == 1
    assert not per.blocked[per.goal_rc]
    assert math.dist(per.goal_rc, (30, 70)) * MPP <= 1.5
    assert np.allclose(per.goal_point_m, g.rc_to_xy(np.array(per.goal_rc)))
    assert tuple(g.xy_to_rc(res.polyline_xy_m[-1])) == per.goal_rc
    # A rock the slack cannot clear leaves no route.
    per.ingest(goal[None] + np.array([[-1.0, 0.0], [0.0, 1.0], [0.0, -1.0], [1.0, 1.0],
                                      [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0], [2.0, 0.0]]))
    assert not per.replan(start).ok


def _ring_sites(g: GridFrame, center_rc: tuple[int, int], radius: float) -> np.ndarray:
    """Rim goal sites: the cells of a one-cell ring around a 'pit' (site m)."""
    r, c = np.mgrid[:g.shape[0], :g.shape[1]]
    d = np.hypot(r - center_rc[0], c - center_rc[1])
    ring = np.argwhere((d > radius) & (d <= radius + 1.0))
    return g.rc_to_xy(ring)


def test_goal_walled_off_retargets_to_the_nearest_reachable_rim_site():
    """Rocks found around the planned goal cut it off: ``retarget`` picks the rim site
    nearest by path cost on the current map (checked against A* to every site), and the
    replan then reaches it on free cells."""
    g = grid()
    sites = _ring_sites(g, (30, 60), 8.0)
    goal_rc = np.array([30, 51])  # the ring's west point
    goal = g.rc_to_xy(goal_rc)
    assert np.any(np.all(g.xy_to_rc(sites) == goal_rc, axis=1))
    prior = np.zeros(g.shape, bool)
    r, c = np.mgrid[:g.shape[0], :g.shape[1]]
    prior[np.hypot(r - 30, c - 60) <= 6.0] = True  # the pit itself
    per = Perception(prior, g, goal, inflate_m=1.0, goal_sites_xy_m=sites)
    start = tuple(g.rc_to_xy(np.array([30, 5])))
    first = per.replan(start)
    assert first.ok and tuple(per.goal_rc) == (30, 51)
    # A wall of rocks (C-space) 3 cells around the goal: no route to it any more.
    ang = np.linspace(0.0, 2.0 * np.pi, 60, endpoint=False)
    wall = goal + 3.0 * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    per.ingest(wall)
    assert not per.replan(start).ok
    new = per.retarget(start)
    assert new is not None and new != (30, 51) and per.goal_retargets == 1
    # The chosen site is the cheapest reachable one (fresh A* to each site as the reference).
    cm = per.costmap()
    s_rc = tuple(int(v) for v in g.xy_to_rc(np.asarray(start)))
    costs = {}
    for rc in per.goal_sites_rc:
        ref = astar(cm, MPP, s_rc, (int(rc[0]), int(rc[1])))
        if ref.found:
            costs[(int(rc[0]), int(rc[1]))] = ref.cost_m
    assert (30, 51) not in costs and costs
    assert costs[new] == pytest.approx(min(costs.values()), rel=1e-6)
    res = per.replan(start)
    assert res.ok and tuple(res.path_rc[-1]) == new
    assert not per.blocked[res.path_rc[:, 0], res.path_rc[:, 1]].any()
    assert np.allclose(per.goal_point_m, g.rc_to_xy(np.array(new)))
    # The goal test accepts any site within the tolerance, and nothing farther.
    site_xy = g.rc_to_xy(np.array(new))
    assert np.allclose(per.goal_site_within(tuple(site_xy + np.array([0.3, 0.2])), 1.0), site_xy)
    assert per.goal_site_within(start, 1.0) is None


def test_retarget_fails_when_no_site_is_reachable():
    g = grid()
    prior = np.zeros(g.shape, bool)
    prior[:, 40] = True  # a wall between the rover and every site
    sites = g.rc_to_xy(np.array([[10, 60], [30, 70], [50, 60]]))
    per = Perception(prior, g, sites[1], inflate_m=1.0, goal_sites_xy_m=sites)
    start = tuple(g.rc_to_xy(np.array([30, 10])))
    assert per.retarget(start) is None
    assert per.goal_rc == (30, 70) and per.goal_retargets == 0
    # Without extra sites only the planned goal is a site.
    only = Perception(np.zeros(g.shape, bool), g, sites[1], inflate_m=1.0)
    assert only.goal_sites_rc.tolist() == [[30, 70]]


def test_costmap_is_the_sum_of_its_layers():
    """The rover's costmap is base 1 + the keep-near bias (ArrayLayer) + the hazards' band
    (HazardLayer) with the prior C-space (ObstacleLayer) and the lethal cells impassable;
    each layer is what it says."""
    g = grid()
    prior = np.zeros(g.shape, bool)
    prior[5:9, 60:64] = True
    route = g.rc_to_xy(np.array([[30, 5], [30, 75]]))
    m = RoverMap(prior, g, inflate_m=1.5, keep_near_xy_m=route, keep_near_cost=0.2,
                 keep_near_cap_m=10.0)
    new = m.ingest(g.rc_to_xy(np.array([[45, 40]])))
    cost = m.costmap()
    lethal = m.hazard_layer.lethal
    assert cost.dtype == np.float32
    assert np.array_equal(cost, compose(m.layers, g.shape))
    assert np.array_equal(np.isinf(cost), prior | lethal)
    assert np.array_equal(m.blocked, prior | lethal)
    assert not (prior & lethal).any()  # a hazard adds only new cells
    # At a cell centre, the lethal cells are the disc stencil (no soft band: soft_m = radius).
    assert lethal.sum() == len(new) == len(disc_stencil(1.5, MPP))
    np.testing.assert_array_equal(m.cost_at(np.argwhere(np.ones(g.shape, bool))), cost.ravel())
    # The bias: 0 on the route, growing linearly with the distance, capped at 10 m.
    bias = m.keep_near_layer.values
    assert np.all(bias[30, 5:76] == 0.0)
    assert bias[25, 40] == pytest.approx(0.2 * 5.0 / 10.0, rel=1e-6)
    assert bias[2, 40] == pytest.approx(0.2, rel=1e-6) and bias.max() == pytest.approx(0.2)
    free = ~m.blocked
    assert np.allclose(cost[free], 1.0 + bias[free], rtol=1e-6)
    # Without a route there is no bias: free cells cost exactly 1.
    plain = RoverMap(prior, g, inflate_m=1.5).costmap()
    assert np.all(plain[~prior] == 1.0) and np.all(np.isinf(plain[prior]))
    assert np.all(route_bias(g, None, 0.2, 10.0) == 0.0)


def test_hazard_layer_blocks_its_masks_and_adds_its_band():
    lethal, veto = np.zeros((4, 5), bool), np.zeros((4, 5), bool)
    lethal[1, 2] = veto[3, 0] = True
    extra = np.zeros((4, 5), np.float32)
    extra[0, 0] = 0.5
    cost = np.ones((4, 5))
    HazardLayer(lethal, extra, veto).apply(cost)
    assert np.isinf(cost[1, 2]) and np.isinf(cost[3, 0]) and np.isinf(cost).sum() == 2
    assert cost[0, 0] == 1.5 and cost[2, 2] == 1.0
    with pytest.raises(InputError, match=r"cost layer 'local hazards' has shape \(4, 5\)"):
        HazardLayer(lethal, extra, veto).apply(np.ones((3, 3)))


def test_goal_sites_near_and_within_match_a_brute_force_search():
    """The O(1) prefilter never hides a site within the tolerance, and ``within`` returns the
    nearest site within it (brute force over every site as the reference)."""
    g = grid()
    rng = np.random.default_rng(5)
    sites = _ring_sites(g, (30, 40), 12.0)
    goals = GoalSites(g, (30, 27), sites)
    assert len(goals) == len(np.unique(g.xy_to_rc(sites), axis=0))
    centres = g.rc_to_xy(goals.sites_rc)
    for tol in (0.8, 1.5):
        for xy in rng.uniform([-25.0, -30.0], [45.0, 20.0], (400, 2)):
            d = np.hypot(*(centres - xy).T)
            got = goals.within(tuple(xy), tol)
            if d.min() <= tol:
                assert goals.near(tuple(xy), tol) is not None
                assert got is not None and np.allclose(got, centres[np.argmin(d)])
            else:
                assert got is None
    # Positions off the map are never near a site.
    assert goals.near((1e4, 1e4), 1.5) is None
