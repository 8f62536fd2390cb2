"""What a simulated mission hands back (``MissionResult``), built by the episode's ``report``
hook from the mission's records: the ``sim.report.SimReport`` and its sections, and the
per-step, ray and route records behind it. Also the record of one replan."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.onboard.perception import ReplanResult, polyline_length_m
from sim.arena import Rocks, TerrainPatch
from sim.mission_setup import reach_m
from sim.report import (
    DECIMALS,
    RayLog,
    Replan,
    Route,
    SimReport,
    StepLog,
    arena_section,
    corridor_covers_track,
    extra_section,
    mission_passed,
    tilt_section,
    verdict_reason,
)
from sim.stop_rules import Verdict

REPLAN_LOG_POINTS = 16  # obstacle points of the scan kept in a replan record
SUSTAINED_TILT_S = 0.2  # a tilt held this long is the body's, not a wheel's jolt
_NO_CELLS = np.zeros((0, 2), np.int64)
_NO_XY = np.zeros((0, 2))
_NO_POINTS = np.zeros((0, 3))


@dataclass
class MissionResult:
    """Everything a run produced: the report and the records behind it."""

    report: SimReport
    steps: StepLog
    rays: RayLog
    routes: list[Route]
    rocks: Rocks  # the arena's rocks (geoms rock_<i>)
    rock_hidden: np.ndarray
    rock_placed: np.ndarray
    rock_on_route: np.ndarray
    terrain: TerrainPatch


def replan_record(t: float, x: float, y: float, why: str, res: ReplanResult, old_rem: float,
                  cells: np.ndarray = _NO_CELLS, cells_xy: np.ndarray = _NO_XY,
                  points: np.ndarray = _NO_POINTS) -> Replan:
    """The ``Replan`` record of one replan from ``(x, y)`` at ``t``."""
    return Replan(t, x, y, why, cells.tolist(), np.round(cells_xy, DECIMALS).tolist(),
                  np.round(points[:REPLAN_LOG_POINTS, :2], DECIMALS).tolist(), old_rem,
                  polyline_length_m(res.polyline_xy_m) if res.ok else math.inf,
                  res.expanded, res.cost_m, list(res.start_rc), res.escaped, res.ok)


def navigation_section(m: Any) -> dict[str, Any]:
    """``report.navigation``: the back-off recoveries, the local planner's motions by mode,
    the vetoes, the local map, and the ground under the rover where it started."""
    per, lm = m.perception, m.perception.local
    return {**m.recovery.summary(), "motions": dict(per.motion.counts),
            "vetoed_cells": per.map.vetoed, "start_tilt_deg": round(m.start_tilt_deg, 2),
            "local_map": {"cell_m": lm.cell_m, "side_cells": lm.n, "points": lm.points_total,
                          "recentred": lm.shifts}}


def sustained_tilt(t_s: np.ndarray, tilt_rad: np.ndarray,
                   hold_s: float = SUSTAINED_TILT_S) -> dict[str, Any]:
    """The largest tilt (deg) held for at least ``hold_s`` (the most that every sample of a
    ``hold_s`` spell exceeds), when and where it began (index into the step log)."""
    t, tilt = np.asarray(t_s, dtype=np.float64), np.degrees(np.asarray(tilt_rad))
    if len(t) < 2:
        return {"hold_s": hold_s, "max_deg": None, "t_s": None, "index": None}
    # Samples spanning hold_s (each holds until the next one), at the log's own rate.
    k = max(math.ceil(hold_s / float(np.median(np.diff(t))) - 1e-9), 1)
    if len(t) < k:
        return {"hold_s": hold_s, "max_deg": None, "t_s": None, "index": None}
    lows = np.lib.stride_tricks.sliding_window_view(tilt, k).min(axis=1)
    i = int(np.argmax(lows))
    return {"hold_s": hold_s, "max_deg": round(float(lows[i]), DECIMALS),
            "t_s": round(float(t[i]), DECIMALS), "index": i}


def _tilt(m: Any, collisions: list, footprint_m: float) -> dict[str, Any]:
    """``report.tilt`` (``sim.report.tilt_section``) and the sustained maximum."""
    out = tilt_section(m.steps, collisions, m.inputs.rated_slope_deg, m.cfg.tilt_margin_deg,
                       m.terrain, footprint_m)
    sus = sustained_tilt(m.steps.t_s, m.steps.tilt_rad)
    i = sus.pop("index")
    if i is not None:
        sus["xy_m"] = [round(float(m.steps.x_m[i]), DECIMALS),
                       round(float(m.steps.y_m[i]), DECIMALS)]
    out["sustained"] = sus
    return out


def mission_result(m: Any, verdict: Verdict, wall_s: float) -> MissionResult:
    """The report and records of ``m`` (a ``sim.episode.Mission`` whose episode ended with
    ``verdict`` after ``wall_s`` seconds)."""
    cfg, per, g, led = m.cfg, m.perception, m.geometry, m.ledger
    w = m.world
    sim_t = w.time_s - m._t0
    p = w.rover.pose
    reached = verdict.name == "goal_reached"
    goal = verdict.site_xy_m if reached else m._goal
    dgoal = math.hypot(goal[0] - p.x, goal[1] - p.y)
    odo, req = m.odometer_m, float(m.inputs.requirement_m)
    passed = mission_passed(reached, odo, req, len(led.collisions))
    covered = corridor_covers_track(m.steps.x_m, m.steps.y_m, m.route0, cfg.corridor_m,
                                    reach_m(cfg.sensor.range_m, g["half_diagonal_m"]))
    report = SimReport(
        verdict=verdict.name, passed=passed,
        reason=verdict_reason(verdict.reason, reached, passed, odo, req), odometer_m=odo,
        requirement_m=req, planned_length_m=m._planned_m, final_dist_to_goal_m=dgoal,
        goal_tolerance_m=cfg.goal_tolerance_m, replans=m.replans,
        hidden=led.hidden_section(m.placed_arc_m, reached, dgoal, goal),
        detections=led.detections, collisions=led.collisions,
        max_tilt_deg=math.degrees(m.max_tilt_rad), sim_time_s=sim_t, wall_time_s=wall_s,
        real_time_factor=sim_t / wall_s if wall_s > 0 else math.inf,
        physics_steps=m.n_ctrl * cfg.control_every, control_steps=m.n_ctrl,
        scans=m.n_scan, terrain_source=m.inputs.terrain_source,
        arena=arena_section(
            m.crop_px, m.terrain, len(m.rocks), cfg.tile_m, m.worlds.built, m.worlds.switches,
            m.worlds.most_rocks, m.truth_rocks_in_crop, cfg.corridor_m, covered,
            m.rocks_cleared_at_lz, g["clearance_m"], m.inflate_m, cfg.sensing, m.setup_wall_s),
        seed=m.seed,
        extra=extra_section(
            len(m.routes), per.cells_blocked_by_detection, per.points_ingested, per.goal_moves,
            per.goal_retargets, goal, m.route0[-1], len(per.goal_sites_rc), (p.x, p.y),
            m.time_limit_s),
        contacts=led.visibility_section(),
        navigation=navigation_section(m),
        tilt=_tilt(m, led.collisions, 2.0 * g["half_length_m"]),
    )
    return MissionResult(report, m.steps, m.rays, m.routes, m.rocks, m.rock_hidden,
                         m.rock_placed, m.rock_on_route, m.terrain)
