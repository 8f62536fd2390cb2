"""CI smoke test of the simulation in the loop, on a small synthetic site (260 x 120 m, gentle
relief): a plan made by the planner's own functions on its map (C-space, A*, line-of-sight
waypoints; a known obstacle block forces a dogleg), rocks the map does not show beside the
route, and two rocks put on the route. The rover must reach the goal, follow the route, see
each placed rock before reaching it, replan around it and touch nothing; driven blind (no
sensing) the same rover hits a placed rock."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from planner.core.frames import GridFrame
from planner.cspace import rover_cspace
from planner.onboard.replanner import simplify
from planner.search.astar import astar
from sim.arena import Rocks, corridor_mask
from sim.episode import Mission, MissionInputs, SimConfig
from sim.interrupts import StopRequested
from sim.report import VERDICTS

ROWS, COLS, MPP = 120, 260, 1.0
FOLLOW_TOL_M = 1.5  # track to the original waypoints, until the first replan
ROUTE_TOL_M = 0.6  # track to the route being followed, after it settled on it


def _site():
    rng = np.random.default_rng(7)
    frame = GridFrame((ROWS, COLS), MPP)
    elev = gaussian_filter(rng.normal(0.0, 1.0, (ROWS, COLS)), 12.0)
    elev = (elev * 3.0 / np.ptp(elev)).astype(np.float32)  # ~3 m of relief: slopes < 5 deg
    occ = np.zeros((ROWS, COLS), bool)
    occ[35:95, 120:135] = True  # a crater field the planner knows about
    obstacle = rover_cspace(occ, MPP, 1.0, 0.5)
    start = tuple(int(v) for v in np.rint(frame.m_to_px(np.array([-100.0, -25.0])))[::-1])
    goal = tuple(int(v) for v in np.rint(frame.m_to_px(np.array([90.0, 5.0])))[::-1])
    res = astar(np.where(obstacle, np.inf, 1.0).astype(np.float32), MPP, start, goal)
    assert res.found
    poly_rc = simplify(res.path, obstacle, MPP)
    route = frame.px_to_m(poly_rc[:, ::-1])
    # Unmapped rocks 0.4-0.8 m (taller than the 0.18 m clearance) 4-15 m beside the route.
    x = rng.uniform(-120, 120, 600)
    y = rng.uniform(-55, 55, 600)
    near = corridor_mask(x, y, route, 30.0) & ~corridor_mask(x, y, route, 8.0)
    d = rng.uniform(0.4, 0.8, near.sum())
    rocks = Rocks(x[near], y[near], d, 0.5 * d)
    return MissionInputs(frame=frame, elevation_m=elev, rocks=rocks, rover_obstacle=obstacle,
                         waypoints_m=route, requirement_m=180.0, margin_m=0.5)


@pytest.fixture(scope="module")
def site():
    return _site()


@pytest.fixture(scope="module")
def run(site):
    mission = Mission(site, hidden_rocks=2, seed=1)
    return mission, mission.run()


def _dist_to_polyline(pts: np.ndarray, line: np.ndarray) -> np.ndarray:
    a, b = line[:-1], line[1:]
    d = b - a
    rel = pts[:, None, :] - a[None]
    t = np.clip((rel * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-12), 0, 1)
    off = rel - t[..., None] * d
    return np.sqrt((off ** 2).sum(-1)).min(1)


def test_reaches_the_goal_without_contact(run, site):
    _mission, res = run
    rep = res.report
    assert rep.contacts["never_seen"] == 0 and rep.navigation["attempts"] == 0
    assert rep.verdict == "goal_reached", rep.reason
    assert rep.passed and not rep.collisions
    assert rep.final_dist_to_goal_m <= rep.goal_tolerance_m
    # The odometer integrates the 3-D track: about the route length, never less than the
    # straight line LZ -> goal.
    route = site.waypoints_m
    assert math.dist(route[0], route[-1]) < rep.odometer_m < 1.15 * rep.planned_length_m
    assert rep.odometer_m == pytest.approx(res.steps.odometer_m[-1])
    assert rep.verdict in VERDICTS and rep.sim_time_s > rep.planned_length_m / 0.5
    # Scans come every 0.25 m of travel (or 10 deg of turn), not on a clock.
    assert rep.odometer_m / 0.3 < rep.scans < rep.odometer_m / 0.2
    # The route crosses rock tiles: the state moved between tile worlds, and every rock the
    # rover could touch or see along its track was in the corridor of rock geoms.
    assert rep.arena["tile_switches"] >= 2 and rep.arena["tile_worlds"] >= 3
    assert rep.arena["rock_geoms_per_world_max"] < rep.arena["rock_geoms"]
    assert rep.arena["corridor_covers_track"]


def test_tile_worlds_drive_like_one_world_with_every_rock(run, site):
    """The same mission with every rock in one world: moving the state between tile worlds
    changes nothing that matters (same verdict, track, replans and detections)."""
    _, res = run
    one = Mission(site, hidden_rocks=2, seed=1, config=SimConfig(tile_m=0)).run()
    a, b = res.report, one.report
    assert b.arena["tile_worlds"] == 1 and b.arena["tile_switches"] == 0
    assert a.verdict == b.verdict and len(a.replans) == len(b.replans) and a.scans == b.scans
    assert [d.rock for d in a.detections] == [d.rock for d in b.detections]
    assert a.odometer_m == pytest.approx(b.odometer_m, abs=0.01)
    n = min(len(res.steps), len(one.steps))
    assert abs(len(res.steps) - len(one.steps)) <= 2
    assert np.abs(res.steps.x_m[:n] - one.steps.x_m[:n]).max() < 0.01
    assert np.abs(res.steps.y_m[:n] - one.steps.y_m[:n]).max() < 0.01


def test_track_follows_the_waypoints(run, site):
    """Until the first replan the track stays on the planned waypoints; after it, D* Lite may
    pick another route of equal grid cost (8-connected grids have many), so from then on the
    check is against whichever route is current."""
    _mission, res = run
    xy = np.stack([res.steps.x_m, res.steps.y_m], axis=1)
    t = res.steps.t_s
    first = res.routes[1].t_s if len(res.routes) > 1 else np.inf
    dev = _dist_to_polyline(xy[t < first], site.waypoints_m)
    assert (t < first).sum() > 1000
    assert dev.max() < FOLLOW_TOL_M, f"left the planned waypoints by {dev.max():.2f} m"
    for k, r in enumerate(res.routes):
        t1 = res.routes[k + 1].t_s if k + 1 < len(res.routes) else np.inf
        sel = (t >= r.t_s + 6.0) & (t < t1)
        if sel.sum():
            d = _dist_to_polyline(xy[sel], r.polyline_xy_m)
            assert d.max() < ROUTE_TOL_M, f"route {k}: off by {d.max():.2f} m"


def test_placed_rocks_seen_before_reached_and_replanned_around(run):
    mission, res = run
    rep = res.report
    assert rep.hidden["placed"] == 2
    assert rep.hidden["placed_detected"] == 2 and rep.hidden["placed_avoided"] == 2
    xy = np.stack([res.steps.x_m, res.steps.y_m], axis=1)
    dets = {d.rock: d for d in rep.detections}
    replans = [r for r in rep.replans if r.reason == "detection"]
    assert len(replans) >= 2
    for i in np.flatnonzero(mission.rock_placed):
        d = dets[int(i)]
        assert d.hidden and d.placed and d.on_route
        rock = np.array([mission.rocks.x_m[i], mission.rocks.y_m[i]])
        gap = np.hypot(*(xy - rock).T) - mission.rocks.diameter_m[i] / 2
        k = int(np.argmin(gap))
        # Seen from at least 2 m off, before the closest approach ...
        assert d.range_m > 2.0 and d.t_s < res.steps.t_s[k]
        # ... a replan followed the detection before the rover got there ...
        assert any(d.t_s <= r.t_s < res.steps.t_s[k] for r in replans)
        # ... and the chassis centre kept more than its half-width from the rock's edge.
        assert gap.min() > mission.geometry["half_width_m"]
    for r in replans:
        assert r.ok and r.conflict_cells_rc and r.expanded > 0
        assert r.new_remaining_m > 0


def test_replans_are_optimal_on_the_rover_map(run):
    """After the whole drive's incremental updates, a D* Lite replan from the last replan's
    position equals a fresh A* on the final rover map."""
    mission, res = run
    per = mission.perception
    last = res.report.replans[-1]
    again = per.replan((last.x_m, last.y_m))
    ref = astar(per.costmap(), per.mpp, again.start_rc, per.goal_rc)
    assert again.ok and ref.found
    assert again.cost_m == pytest.approx(ref.cost_m, rel=1e-6)


def test_blind_rover_hits_a_placed_rock(site):
    blind = Mission(site, hidden_rocks=2, seed=1, config=SimConfig(sensing=False))
    rep = blind.run().report
    assert rep.verdict == "collision" and not rep.passed
    assert blind.rock_placed[rep.collisions[0].rock]
    assert not rep.replans and rep.scans == 0
    # Never scanned: the rock it hit was never in any field of view, and the report says so.
    assert rep.collisions[0].visibility == "outside_fov"
    assert rep.contacts["by_visibility"]["outside_fov"] == 1
    assert rep.contacts["in_view_before_contact"] == 0


def test_report_json_round_trip(run, tmp_path):
    _, res = run
    path = res.report.write(tmp_path / "report.json")
    doc = json.loads(path.read_text())
    assert doc["schema"] == "rover-mission/sim-report" and doc["verdict"] == "goal_reached"
    assert doc["passed"] is True and doc["replan_count"] == len(res.report.replans)
    assert doc["meets_requirement"] is True
    assert set(doc["hidden"]) >= {"placed", "met", "detected", "avoided"}


def _walled_goal_site(with_rim: bool) -> MissionInputs:
    """Flat 90 x 50 m site, a straight 56 m route to a goal that a ring of rocks (0.6 m, not
    on the rover's map, gaps narrower than the rover) encloses; rim goal sites 8-12 m north
    and south of the goal along x = 25.5 m."""
    frame = GridFrame((50, 90), 1.0)
    goal = np.array([25.5, 0.5])
    ang = np.linspace(0.0, 2.0 * np.pi, 28, endpoint=False)
    d = np.full(len(ang), 0.6)
    rocks = Rocks(goal[0] + 3.5 * np.cos(ang), goal[1] + 3.5 * np.sin(ang), d, 0.5 * d)
    ys = np.r_[np.arange(-12, -7), np.arange(8, 13)] + 0.5
    rim = np.r_[np.stack([np.full(len(ys), 25.5), ys], axis=1), goal[None]]
    return MissionInputs(frame=frame, elevation_m=np.zeros(frame.shape, np.float32),
                         rocks=rocks, rover_obstacle=np.zeros(frame.shape, bool),
                         waypoints_m=np.array([[-30.5, 0.5], goal]), requirement_m=40.0,
                         margin_m=0.5, rim_goals_m=rim if with_rim else None)


def test_walled_off_goal_retargets_to_another_rim_site():
    site = _walled_goal_site(with_rim=True)
    rep = Mission(site, hidden_rocks=0, seed=0).run().report
    assert rep.verdict == "goal_reached" and rep.passed and not rep.collisions, rep.reason
    why = [r.reason for r in rep.replans]
    assert "goal_retarget" in why and rep.replans[why.index("goal_retarget")].ok
    assert not rep.replans[why.index("goal_retarget") - 1].ok  # the planned goal was cut off
    assert rep.extra["goal_retargets"] == 1
    # It ended at one of the other rim sites, not at the planned goal.
    end = np.array(rep.extra["goal_final_xy_m"])
    assert np.min(np.hypot(*(site.rim_goals_m[:-1] - end).T)) < 1e-6
    assert rep.extra["goal_final_from_planned_m"] >= 8.0 - 1e-6
    assert rep.final_dist_to_goal_m <= rep.goal_tolerance_m
    # Without the rim goals (the planned goal only) the same traverse ends stuck.
    alone = Mission(_walled_goal_site(with_rim=False), hidden_rocks=0, seed=0).run().report
    assert alone.verdict == "stuck" and "goal_retarget" not in [r.reason for r in alone.replans]


@pytest.mark.parametrize("stop, who", [(StopRequested("task timeout"), "task timeout"),
                                       (KeyboardInterrupt(), "Ctrl-C")])
def test_interrupted_drive_still_reports(site, stop, who, tmp_path):
    """A stop requested mid-drive (raised here from the first progress message, at a tenth
    of the route) ends the episode with the verdict ``interrupted``; the report is still
    built, from the records up to that step."""
    def progress(msg: str) -> None:
        if "odometer" in msg and "( 10 %)" in msg:
            raise stop

    res = Mission(site, hidden_rocks=2, seed=1).run(progress=progress)
    rep = res.report
    assert rep.verdict == "interrupted" and not rep.passed
    assert rep.reason.startswith(f"interrupted ({who}) at t = ")
    assert 0.1 * rep.planned_length_m <= rep.odometer_m < 0.15 * rep.planned_length_m
    assert rep.odometer_m == pytest.approx(res.steps.odometer_m[-1])
    assert rep.control_steps == len(res.steps) - 1 and rep.scans > 0
    doc = json.loads(rep.write(tmp_path / "report.json").read_text())
    assert doc["verdict"] == "interrupted" and doc["hidden"]["placed"] == 2
