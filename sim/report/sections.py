"""The report's computed sections: ``report.arena`` (the crop, heightfield and rock worlds, and
whether the corridor of rock geoms covered the track), ``report.tilt`` (the tilt's distribution
and the worst tilt, with the truth terrain's slope there) and ``report.extra``.

Units: m, s, rad in arrays; degrees only where the name says ``_deg``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sim.arena import TerrainPatch, corridor_mask
from sim.report.document import DECIMALS, Collision
from sim.report.track import StepLog

# Tilts the report counts the time above [deg].
TILT_THRESHOLDS_DEG = (10.0, 15.0, 20.0)
# Track samples for the corridor check: every this many control steps (1 s at 20 Hz, under
# 0.5 m of travel: far less than the corridor's slack).
COVERAGE_EVERY_STEPS = 20


def corridor_covers_track(x_m: np.ndarray, y_m: np.ndarray, route_xy_m: np.ndarray,
                          corridor_m: float, reach_m: float) -> bool:
    """Rocks are geoms only within ``corridor_m / 2`` of the plan: True when everything the
    rover could touch or see (``reach_m``) from its track lay inside that corridor, i.e. the
    track stayed within ``corridor_m / 2 - reach_m`` of the route."""
    track = np.stack([x_m[::COVERAGE_EVERY_STEPS], y_m[::COVERAGE_EVERY_STEPS]], axis=1)
    return bool(len(track) == 0 or corridor_mask(
        track[:, 0], track[:, 1], route_xy_m, max(corridor_m - 2.0 * reach_m, 0.0)).all())


def arena_section(crop_px: tuple[int, int, int, int], terrain: TerrainPatch, rock_geoms: int,
                  tile_m: float, tile_worlds: int, tile_switches: int, most_rocks: int,
                  truth_in_crop: int, corridor_m: float, covered: bool, cleared_at_lz: int,
                  clearance_m: float, inflate_m: float, sensing: bool,
                  setup_wall_s: float) -> dict[str, Any]:
    """``report.arena``: the crop, the heightfield, the rock geoms and their worlds."""
    return {
        "crop_px_rows_cols": list(crop_px),
        "crop_m": [round(v, DECIMALS) for v in terrain.bounds_m],
        "hfield_shape": list(terrain.elevation_m.shape),
        "hfield_mpp": terrain.mpp,
        "rock_geoms": rock_geoms,
        "tile_m": tile_m,
        "tile_worlds": tile_worlds,
        "tile_switches": tile_switches,
        "rock_geoms_per_world_max": most_rocks,
        "truth_rocks_above_clearance_in_crop": truth_in_crop,
        "corridor_m": corridor_m,
        "corridor_covers_track": covered,
        "rocks_cleared_at_lz": cleared_at_lz,
        "rover_clearance_m": clearance_m,
        "inflate_m": inflate_m,
        "sensing": sensing,
        "setup_wall_s": round(setup_wall_s, 3),
    }


def tilt_section(steps: StepLog, collisions: list[Collision], rated_slope_deg: float,
                 margin_deg: float, terrain: TerrainPatch | None = None,
                 footprint_m: float = 1.0) -> dict[str, Any]:
    """``report.tilt``: the body tilt's distribution over the drive (median, p99, max; seconds
    above each of ``TILT_THRESHOLDS_DEG`` and the rated slope), and where and when the worst
    tilt was, and on what: ``rock contact`` when the rover touched a rock then (any touch ends
    the run, so only at its very end), else ``terrain``, with the slope of the truth terrain
    there over the rover's ``footprint_m`` (from the arena's heightfield ``terrain``)."""
    t, tilt = steps.t_s, np.degrees(steps.tilt_rad)
    out: dict[str, Any] = {"rated_slope_deg": rated_slope_deg, "margin_deg": margin_deg,
                           "unsafe_above_deg": rated_slope_deg + margin_deg}
    if len(t) == 0:
        return out
    dt = np.diff(t, append=t[-1])  # each sample holds until the next
    above = {f"{a:g}": round(float(dt[tilt > a].sum()), DECIMALS) for a in TILT_THRESHOLDS_DEG}
    k = int(np.argmax(tilt))
    x, y, tk = float(steps.x_m[k]), float(steps.y_m[k]), float(t[k])
    on_rock = any(abs(c.t_s - tk) <= 2.0 * float(np.median(dt[:-1]) if len(dt) > 1 else 0.0)
                  for c in collisions)
    worst = {"tilt_deg": round(float(tilt[k]), DECIMALS), "t_s": round(tk, DECIMALS),
             "xy_m": [round(x, DECIMALS), round(y, DECIMALS)],
             "odometer_m": round(float(steps.odometer_m[k]), DECIMALS),
             "on": "rock contact" if on_rock else "terrain"}
    if terrain is not None:
        worst["terrain_slope_deg"] = round(terrain_slope_deg(terrain, x, y, footprint_m),
                                           DECIMALS)
    out.update({"median_deg": round(float(np.median(tilt)), DECIMALS),
                "p99_deg": round(float(np.percentile(tilt, 99)), DECIMALS),
                "max_deg": round(float(tilt[k]), DECIMALS),
                "seconds_above_deg": above,
                "seconds_above_rated": round(float(dt[tilt > rated_slope_deg].sum()), DECIMALS),
                # the longest spell over rated + margin (unsafe_tilt needs it to last)
                "longest_over_unsafe_s": round(_longest_spell_s(
                    dt, tilt > rated_slope_deg + margin_deg), DECIMALS),
                "worst": worst})
    return out


def _longest_spell_s(dt: np.ndarray, over: np.ndarray) -> float:
    """The longest run of consecutive samples where ``over`` holds, in seconds."""
    if not over.any():
        return 0.0
    run = np.where(over, dt, 0.0)
    # cumulative sum restarted at every False sample
    c = np.cumsum(run)
    reset = np.maximum.accumulate(np.where(over, 0.0, c))
    return float((c - reset).max())


def terrain_slope_deg(terrain: TerrainPatch, x_m: float, y_m: float,
                      footprint_m: float) -> float:
    """Slope [deg] of the least-squares plane of the heightfield over a ``footprint_m`` square
    centred on site ``(x, y)`` (the nearest cells, at least 3 x 3)."""
    z = terrain.elevation_m
    mpp = terrain.mpp
    col_f, row_f = terrain.xy_to_colrow(x_m, y_m)
    col, row = round(float(col_f)), round(float(row_f))
    h = max(1, round(footprint_m / mpp / 2.0))
    r0, r1 = max(row - h, 0), min(row + h + 1, z.shape[0])
    c0, c1 = max(col - h, 0), min(col + h + 1, z.shape[1])
    if r1 - r0 < 2 or c1 - c0 < 2:
        return float("nan")
    patch = np.asarray(z[r0:r1, c0:c1], dtype=np.float64)
    rr, cc = np.mgrid[r0:r1, c0:c1]
    a = np.column_stack([np.ones(patch.size), cc.ravel() * mpp, -rr.ravel() * mpp])
    coef, *_ = np.linalg.lstsq(a, patch.ravel(), rcond=None)
    return float(np.degrees(np.arctan(np.hypot(coef[1], coef[2]))))


def extra_section(routes: int, cells_blocked: int, obstacle_points: int, goal_moves: int,
                  goal_retargets: int, goal_xy_m: np.ndarray, planned_goal_xy_m: np.ndarray,
                  rim_sites: int, rover_xy_m: tuple[float, float],
                  time_limit_s: float) -> dict[str, Any]:
    """``report.extra``: the onboard map's and goal's figures."""
    return {"routes": routes,
            "cells_blocked_by_detection": cells_blocked,
            "obstacle_points": obstacle_points,
            "goal_moves": goal_moves,
            "goal_retargets": goal_retargets,
            "goal_final_xy_m": [round(float(v), DECIMALS) for v in goal_xy_m],
            "goal_final_from_planned_m": round(math.dist(goal_xy_m, planned_goal_xy_m),
                                               DECIMALS),
            "rim_goal_sites_in_map": rim_sites,
            "final_dist_to_planned_goal_m": math.dist(rover_xy_m, planned_goal_xy_m),
            "time_limit_s": time_limit_s}
