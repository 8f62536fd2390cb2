"""Terrain layers: slope and step over a footprint are exact on planes and bumps; the slope
layer makes a ramp over the limit impassable and a slope just under it costlier than flat
ground; the planner never routes across a ramp steeper than its limit (and would without the
layers); steep walls become hazards; the lander's slope limit rejects LZs; a DTM refined by
shading keeps the DTM's long wavelengths and the image's short ones."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from planner.config import (
    BandConfig,
    GoalConfig,
    LanderConfig,
    MissionConfig,
    RoverConfig,
    TerrainConfig,
)
from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.costmap import compose, slope_layer
from planner.mission import plan_on_map, planning_space, site_from_masks
from planner.search.astar import astar
from planner.terrain import (
    Terrain,
    plane_gradient,
    slope_and_step,
    slope_deg,
    step_m,
    terrain_layers,
    window_cells,
)

MPP = 1.0


def _plane(shape, slope_deg_, azimuth_deg, mpp=MPP) -> np.ndarray:
    """z rising at ``slope_deg_`` toward ``azimuth_deg`` (clockwise from north)."""
    rows, cols = np.indices(shape, dtype=np.float64)
    x, y = cols * mpp, -rows * mpp  # east, north
    a = math.radians(azimuth_deg)
    g = math.tan(math.radians(slope_deg_))
    return (g * (x * math.sin(a) + y * math.cos(a))).astype(np.float32)


@pytest.mark.parametrize("slope, azimuth", [(0.0, 0.0), (7.0, 30.0), (19.5, 200.0),
                                            (35.0, 90.0)])
@pytest.mark.parametrize("baseline_m", [3.0, 5.0, 11.0])
def test_slope_of_a_plane_is_its_tilt_and_its_step_zero(slope, azimuth, baseline_m):
    z = _plane((40, 50), slope, azimuth)
    inner = (slice(8, -8), slice(8, -8))  # away from the mirrored edges
    np.testing.assert_allclose(slope_deg(z, MPP, baseline_m)[inner], slope, atol=1e-3)
    s, st = slope_and_step(z, MPP, baseline_m)
    np.testing.assert_allclose(s[inner], slope, atol=1e-3)
    assert float(st[inner].max()) < 1e-3
    gx, gy = plane_gradient(z, MPP, window_cells(baseline_m, MPP))
    a = math.radians(azimuth)
    t = math.tan(math.radians(slope))
    np.testing.assert_allclose(gx[inner], t * math.sin(a), atol=1e-4)  # east
    np.testing.assert_allclose(gy[inner], t * math.cos(a), atol=1e-4)  # north


def test_step_is_the_largest_deviation_from_the_footprint_plane():
    z = _plane((30, 30), 10.0, 45.0)
    z[15, 15] += 0.5
    st = step_m(z, MPP, 3.0)
    # At the bump the 3 x 3 plane is lifted by 0.5 / 9 everywhere: the bump stands 8/9 of it out.
    assert st[15, 15] == pytest.approx(0.5 * 8 / 9, abs=1e-4)
    assert st[15, 17] > 0 and st[15, 18] < 1e-3  # beyond one cell the footprint misses it


def test_slope_layer_ramp_over_the_limit_is_impassable_under_it_costlier():
    limit = 14.0
    flat = compose([], (60, 60))
    for s, passable in ((limit - 0.5, True), (limit + 0.5, False)):
        slope = slope_deg(_plane((60, 60), s, 90.0), MPP, 3.0)
        cost = compose([slope_layer(slope, limit, 2.0)], slope.shape)
        res = astar(cost, MPP, (30, 5), (30, 55))
        if passable:
            ref = astar(flat, MPP, (30, 5), (30, 55))
            # a route on a slope just under the limit costs 1 + 2 (s / limit)^2 per metre
            assert res.cost_m == pytest.approx(ref.cost_m * (1 + 2 * ((limit - 0.5) / limit) ** 2),
                                               rel=1e-4)
            assert res.cost_m > 2.5 * ref.cost_m
        else:
            assert not res.found


def test_layer_limits_and_walls_from_config():
    frame = GridFrame((40, 40), MPP)
    z = _plane((40, 40), 30.0, 0.0)
    z[:, :20] = 0.0  # west half flat, east half a 30 deg wall face
    cfg = MissionConfig()
    lay = terrain_layers(Terrain(z, frame, "dem", "test", "exact"), cfg)
    assert lay.slope_limit_deg == cfg.rover.max_slope_deg - cfg.terrain.slope_margin_deg
    inner = slice(6, -6)  # rows away from the mirrored edges
    assert lay.wall[inner, 25:-3].all() and not lay.wall[:, :15].any()
    assert lay.impassable[inner, 25:-3].all() and not lay.impassable[:, 3:15].any()
    assert lay.lander_too_steep[inner, 30:-6].all() and not lay.lander_too_steep[:, 3:12].any()


# ---- the planner on a synthetic site: a plateau ringed by a scarp with one gentle ramp ------

SIZE = 360
PIT_R = 14.0
SCARP_R = (60.0, 66.0)  # the scarp rises 3 m over 6 m (27 deg) between these radii
GAP_DEG = (80.0, 100.0)  # ... except toward the east, where it rises over 30 m (6 deg)


def _scarp_site():
    rows, cols = np.indices((SIZE, SIZE), dtype=np.float64)
    c = (SIZE - 1) / 2.0
    dx, dy = cols - c, c - rows
    r = np.hypot(dx, dy)
    az = np.degrees(np.arctan2(dx, dy)) % 360.0
    gap = (az > GAP_DEG[0]) & (az < GAP_DEG[1])
    inner, outer = SCARP_R
    steep = 3.0 * np.clip((outer - r) / (outer - inner), 0.0, 1.0)
    gentle = 3.0 * np.clip((outer + 24.0 - r) / (outer + 24.0 - inner), 0.0, 1.0)
    z = np.where(gap, gentle, steep)
    z = np.where(r < PIT_R, z - 20.0, z).astype(np.float32)  # the pit, inside the plateau
    pit = r < PIT_R
    frame = GridFrame((SIZE, SIZE), MPP)
    site = site_from_masks(frame, np.zeros_like(pit), pit, source="synthetic")
    return site, Terrain(z, frame, "dem", "synthetic", "exact"), r, az


def _scarp_cfg(**kw) -> MissionConfig:
    return MissionConfig(requirement_m=100.0, lander=LanderConfig(10.0),
                         band=BandConfig(110.0, 150.0, 300),
                         goal=GoalConfig(min_view=0.0, search_m=6.0), **kw)


def _dense_rc(polyline_rc: np.ndarray) -> np.ndarray:
    pts = []
    for a, b in itertools.pairwise(polyline_rc):
        n = max(2, int(np.ceil(np.hypot(*(b - a)) / 0.1)) + 1)
        pts.append(a + (b - a) * np.linspace(0, 1, n)[:, None])
    return np.rint(np.concatenate(pts)).astype(int)


def test_a_ramp_steeper_than_the_limit_is_never_planned_across():
    site, terrain, r, az = _scarp_site()
    cfg = _scarp_cfg()
    plan = plan_on_map(site, cfg, seed=0, terrain=terrain)
    slope = plan.terrain.rover_slope_deg
    limit = plan.terrain.slope_limit_deg
    over = slope > limit
    assert over[(r > SCARP_R[0] + 1) & (r < SCARP_R[1] - 1)].mean() > 0.85  # the scarp is real
    path = plan.best.path_rc
    assert not over[path[:, 0], path[:, 1]].any(), "the grid path crosses the steep scarp"
    dense = _dense_rc(plan.best.polyline_rc)
    assert not over[dense[:, 0], dense[:, 1]].any(), "a waypoint segment cuts the scarp"
    # It climbs through the gentle ramp: where the route crosses the scarp's radii.
    on_scarp = (r[path[:, 0], path[:, 1]] > SCARP_R[0]) & (r[path[:, 0], path[:, 1]] < SCARP_R[1])
    crossing = az[path[on_scarp, 0], path[on_scarp, 1]]
    assert len(crossing) and np.all((crossing > GAP_DEG[0] - 5) & (crossing < GAP_DEG[1] + 5))
    assert plan.route_terrain.worst_slope_deg <= limit
    # Without the layers the same planner goes straight over the scarp.
    blind = plan_on_map(site, cfg.replace(terrain=TerrainConfig(source="none")), seed=0,
                        terrain=terrain)
    bp = blind.best.path_rc
    assert over[bp[:, 0], bp[:, 1]].any()


def test_route_on_a_slope_just_under_the_limit_costs_more_than_on_flat_ground():
    frame = GridFrame((SIZE, SIZE), MPP)
    pit = np.hypot(*(np.indices((SIZE, SIZE)) - (SIZE - 1) / 2.0)) < PIT_R
    site = site_from_masks(frame, np.zeros_like(pit), pit, source="synthetic")
    # A lander that may set down on the tilted ground too (this is about the rover's cost).
    cfg = _scarp_cfg().replace(lander=LanderConfig(10.0, max_slope_deg=20.0))
    lim = cfg.rover.max_slope_deg - cfg.terrain.slope_margin_deg
    flat = Terrain(np.zeros((SIZE, SIZE), np.float32), frame, "dem", "flat", "exact")
    tilted = Terrain(_plane((SIZE, SIZE), lim - 0.5, 45.0), frame, "dem", "tilted", "exact")
    a = plan_on_map(site, cfg, seed=0, terrain=flat)
    b = plan_on_map(site, cfg, seed=0, terrain=tilted)
    assert b.route_terrain.worst_slope_deg == pytest.approx(lim - 0.5, abs=0.01)
    per_m_a = a.best.cost_m / a.best.grid_length_m
    per_m_b = b.best.cost_m / b.best.grid_length_m
    assert per_m_a == pytest.approx(1.0, abs=0.01)
    assert per_m_b == pytest.approx(1 + cfg.terrain.slope_cost * ((lim - 0.5) / lim) ** 2,
                                    rel=0.01)


def test_walls_become_hazards_and_the_lander_needs_level_ground():
    site, terrain, r, az = _scarp_site()
    cfg = _scarp_cfg()
    ps = planning_space(site, cfg, 0, terrain=terrain)
    scarp_wall = ps.terrain.wall & (r > PIT_R + 3)  # the scarp's, not the pit's own wall
    assert scarp_wall.any() and not site.occupancy[scarp_wall].any()  # from the terrain alone
    # The lander's C-space (a 10 m disc) grows around the scarp as around any hazard.
    away = ~((az > GAP_DEG[0] - 10) & (az < GAP_DEG[1] + 10))
    assert ps.lander_obstacle[(r > SCARP_R[1]) & (r < SCARP_R[1] + 4) & away].all()
    assert not ps.lander_obstacle[(r > SCARP_R[1] + 8) & (r < SCARP_R[1] + 12) & away].any()
    # A site tilted 12 deg everywhere has no LZ level enough for a 10 deg lander.
    frame = site.frame
    tilted = Terrain(_plane(frame.shape, 12.0, 10.0), frame, "dem", "tilted", "exact")
    with pytest.raises(InputError, match=r"lander\.max_slope_deg"):
        planning_space(site, cfg.replace(rover=RoverConfig(max_slope_deg=25.0)), 0,
                       terrain=tilted)


def test_blocked_rim_says_which_slope_and_stand_off_would_open_it():
    frame = GridFrame((SIZE, SIZE), MPP)
    rows, cols = np.indices((SIZE, SIZE), dtype=np.float64)
    r = np.hypot(cols - (SIZE - 1) / 2.0, rows - (SIZE - 1) / 2.0)
    pit = r < PIT_R
    site = site_from_masks(frame, np.zeros_like(pit), pit, source="synthetic")
    # 17 deg ground all round the pit out to 40 m: over the planning limit (14), under the
    # rated slope (20) and the walls (25).
    z = np.where(r < 40.0, math.tan(math.radians(17.0)) * (40.0 - r), 0.0).astype(np.float32)
    terrain = Terrain(z, frame, "dem", "cone", "exact")
    with pytest.raises(InputError) as e:
        plan_on_map(site, _scarp_cfg(), seed=0, terrain=terrain)
    msg = str(e.value)
    assert "no vantage" in msg and "\n" not in msg
    assert "rover.max_slope_deg >= 23" in msg  # 17 deg on the DTM plus the 6 deg margin
    assert "raise goal.search_m to" in msg  # level ground begins 26 m back from the edge
    cfg = _scarp_cfg().replace(goal=GoalConfig(min_view=0.0, search_m=30.0))
    assert plan_on_map(site, cfg, seed=0, terrain=terrain).goal_rc is not None


def test_terrain_and_goal_config_sections(tmp_path):
    from planner.config import load_config

    p = tmp_path / "m.toml"
    p.write_text("[rover]\nmax_slope_deg = 18\n[terrain]\nsource = 'none'\nslope_margin_deg = 4"
                 "\n[goal]\nmode = 'nearest-rim'\nmin_view = 0.3\n[lander]\nmax_slope_deg = 8\n")
    cfg = load_config(p)
    assert cfg.rover.max_slope_deg == 18.0 and cfg.terrain.source == "none"
    assert cfg.goal.mode == "nearest-rim" and cfg.goal.min_view == 0.3
    assert cfg.lander.max_slope_deg == 8.0
    bad = [("[goal]\nmode = 'best'", "goal.mode"),
           ("[terrain]\nsource = 'lidar'", "terrain.source"),
           ("[terrain]\nslope_margin_deg = 20", "terrain.slope_margin_deg"),
           ("[terrain]\nwall_slope_deg = 15", "terrain.wall_slope_deg"),
           ("[goal]\nmin_view = 1.5", "goal.min_view"),
           ("[rover]\nmax_slope_deg = 0", "rover.max_slope_deg"),
           ("[lander]\nfootprint_m = -1", "lander.max_slope_deg"),
           ("[terrain]\nrefine_m = -1", "terrain.refine_m"), ("[goal]\nnope = 1", "unknown key")]
    for text, field in bad:
        p.write_text(text)
        with pytest.raises(InputError) as e:
            load_config(p)
        assert field in str(e.value) and "\n" not in str(e.value), text


def test_routes_keep_their_distance_from_steep_ground():
    """The slope cost grows with the steepest slope within terrain.corridor_m: next to a wall
    the ground costs as much as ground at the limit, beyond the corridor it is free again."""
    frame = GridFrame((60, 80), MPP)
    z = np.zeros((60, 80), np.float32)
    z[:, 40:] = np.tan(np.radians(40.0)) * np.arange(40)[None, :]  # a wall face from col 40
    cfg = MissionConfig()
    lay = terrain_layers(Terrain(z, frame, "dem", "test", "exact"), cfg)
    from planner.terrain import cost_layers

    cost = compose(cost_layers(lay, cfg.terrain), z.shape)
    # The footprint first feels the wall at column 40; the corridor reaches 4 cells back.
    near = 40 - round(cfg.terrain.corridor_m)
    assert lay.rover_slope_deg[30, near] < 0.1  # flat ground, inside the corridor
    assert cost[30, near] == pytest.approx(1.0 + cfg.terrain.slope_cost, rel=1e-6)
    assert cost[30, near - 2] == pytest.approx(1.0)  # beyond it: free
    assert cost[30, 10] == pytest.approx(1.0)
    assert np.isinf(cost[30, 45:-3]).all()  # on the wall: impassable
