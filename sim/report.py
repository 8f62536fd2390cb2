"""What a simulated traverse produced, and the report built from it: per-step records (numpy
columns, for columnar logging), the replans, the first detection of each obstacle, sensor rays
at a reduced rate, the routes, and the ``SimReport`` written as ``report.json`` with its
sections (hidden-rock accounting, arena, extra).

Verdicts: ``goal_reached``, ``stuck``, ``tipped_over``, ``unsafe_tilt``, ``collision``,
``time_limit``, ``interrupted`` (the stop rules: ``sim.stop_rules``). ``tilt_section``: how
long the rover tilted past 10, 15 and 20 deg, and where its worst tilt was and on what. A run
passes when the goal is reached, the odometer reaches the requirement, and no rock was touched
(``mission_passed``).

Units: m, s, rad in arrays; degrees only where the name says ``_deg``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planner.core.atomic import atomic_write_json, atomic_write_with
from sim.arena import Rocks, TerrainPatch, corridor_mask

REPORT_SCHEMA = "rover-mission/sim-report"
REPORT_SCHEMA_VERSION = 1
VERDICTS = ("goal_reached", "stuck", "tipped_over", "unsafe_tilt", "collision", "time_limit",
            "interrupted")
# Tilts the report counts the time above [deg].
TILT_THRESHOLDS_DEG = (10.0, 15.0, 20.0)
# Report positions and sizes to the centimetre.
DECIMALS = 2
# A hidden on-route rock counts as left behind once the rover ended this much closer to the
# goal than the rock is (or reached the goal).
PASSED_BY_M = 2.0
# Track samples for the corridor check: every this many control steps (1 s at 20 Hz, under
# 0.5 m of travel: far less than the corridor's slack).
COVERAGE_EVERY_STEPS = 20
STEP_FIELDS = ("t_s", "x_m", "y_m", "z_m", "yaw_rad", "speed_m_s", "tilt_rad", "odometer_m",
               "dist_to_goal_m", "v_cmd_m_s", "omega_cmd_rad_s", "cross_track_m")
_STEP_INDEX = {k: i for i, k in enumerate(STEP_FIELDS)}


class StepLog:
    """Per-control-step records as growable float64 columns (``STEP_FIELDS``). ``arrays()``
    gives trimmed views, ready for ``rr.send_columns``."""

    def __init__(self, capacity: int = 4096) -> None:
        self._n = 0
        # One (fields, capacity) block: a step is one column assignment (this runs at 20 Hz),
        # and each field's column is a contiguous row.
        self._buf = np.empty((len(STEP_FIELDS), max(capacity, 16)))

    def __len__(self) -> int:
        return self._n

    def append(self, *values: float) -> None:
        """One row, values in ``STEP_FIELDS`` order."""
        n = self._n
        if n == self._buf.shape[1]:
            self._buf = np.concatenate([self._buf, np.empty_like(self._buf)], axis=1)
        self._buf[:, n] = values
        self._n = n + 1

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: self._buf[i, :self._n] for i, k in enumerate(STEP_FIELDS)}

    def __getattr__(self, name: str) -> np.ndarray:
        if name in _STEP_INDEX:
            return self._buf[_STEP_INDEX[name], :self._n]
        raise AttributeError(name)


@dataclass
class RayLog:
    """Hazard-sensor rays at a reduced rate: scan times (K,), origins (K, 3) and hit points
    (K, N, 3) float32, NaN where a ray hit nothing within range."""

    t_s: list[float] = field(default_factory=list)
    origins: list[np.ndarray] = field(default_factory=list)
    points: list[np.ndarray] = field(default_factory=list)

    def add(self, t_s: float, origin: np.ndarray, points: np.ndarray) -> None:
        self.t_s.append(float(t_s))
        self.origins.append(np.asarray(origin, dtype=np.float32))
        self.points.append(np.asarray(points, dtype=np.float32))

    def arrays(self) -> dict[str, np.ndarray]:
        if not self.t_s:
            return {"t_s": np.zeros(0), "origins": np.zeros((0, 3), np.float32),
                    "points": np.zeros((0, 0, 3), np.float32)}
        return {"t_s": np.asarray(self.t_s), "origins": np.stack(self.origins),
                "points": np.stack(self.points)}


@dataclass
class Route:
    """A route the rover followed from ``t_s`` on: waypoints (m, 2) site metres."""

    t_s: float
    polyline_xy_m: np.ndarray
    length_m: float
    cause: str  # "plan" or "replan"


@dataclass
class Replan:
    """One replan: when and where, why (the blocked cells on the route ahead and the detection
    points of that scan), remaining route length before/after, D* Lite expansions and cost."""

    t_s: float
    x_m: float
    y_m: float
    reason: str
    conflict_cells_rc: list[list[int]]
    conflict_xy_m: list[list[float]]
    detections_xy_m: list[list[float]]
    old_remaining_m: float
    new_remaining_m: float
    expanded: int
    cost_m: float
    start_rc: list[int]
    escaped: bool
    ok: bool


@dataclass
class Detection:
    """First sensor hit of one rock (truth attribution, for the report only: the perception
    sees only points). ``hidden``: not in the planner's map; ``placed``: a rock put on the
    route on purpose; ``on_route``: the planned route passes over it."""

    t_s: float
    rock: int
    x_m: float
    y_m: float
    diameter_m: float
    height_m: float
    range_m: float
    rover_xy_m: list[float]
    hidden: bool
    placed: bool
    on_route: bool


@dataclass
class Collision:
    """A rover-rock contact. ``visibility``: what the cameras had of the rock before it
    (``RockLedger.visibility``): ``seen``, ``under_threshold``, ``occluded``, ``blind_zone``,
    ``outside_fov``."""

    t_s: float
    rock: int
    x_m: float
    y_m: float
    diameter_m: float
    height_m: float
    hidden: bool
    detected_before: bool
    rover_xy_m: list[float]
    visibility: str = ""


# Why a rock the rover touched was, or was not, on its map (RockLedger.visibility): the first
# that applies. The first three had the rock in the field of view in at least one scan.
VISIBILITY = ("seen", "under_threshold", "occluded", "blind_zone", "outside_fov")
VISIBILITY_NOTES = {
    "seen": "a ray hit it above the obstacle threshold before contact",
    "under_threshold": "rays hit it, but never above the obstacle threshold",
    "occluded": "in the field of view and range in a scan, but no ray reached it (terrain or "
                "another rock in front, or between the rays)",
    "blind_zone": "across the view but only ever nearer than the minimum range or below the "
                  "lowest ray (the near field beside and under the chassis)",
    "outside_fov": "never in the field of view within range (beside or behind the view)",
}


def _clean(v: Any) -> Any:
    """JSON-safe: numpy scalars to Python, non-finite floats to None."""
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_clean(x) for x in v]
    if isinstance(v, np.ndarray):
        return _clean(v.tolist())
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


@dataclass
class SimReport:
    """The run's verdict and figures (``report.json``)."""

    verdict: str
    passed: bool
    reason: str
    odometer_m: float
    requirement_m: float
    planned_length_m: float
    final_dist_to_goal_m: float
    goal_tolerance_m: float
    replans: list[Replan]
    hidden: dict[str, Any]
    detections: list[Detection]
    collisions: list[Collision]
    max_tilt_deg: float
    sim_time_s: float
    wall_time_s: float
    real_time_factor: float
    physics_steps: int
    control_steps: int
    scans: int
    terrain_source: str
    arena: dict[str, Any]
    seed: int
    extra: dict[str, Any] = field(default_factory=dict)
    # Rocks touched by what the cameras had of them (RockLedger.visibility_section).
    contacts: dict[str, Any] = field(default_factory=dict)
    # The onboard navigation: back-off and re-scan recoveries (planner.onboard.recovery),
    # the local planner's motions by mode, vetoes, the local map, the tilt at the start.
    navigation: dict[str, Any] = field(default_factory=dict)
    # The tilt distribution against the rated slope and where the worst tilt was (tilt_section).
    tilt: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d = {"schema": REPORT_SCHEMA, "schema_version": REPORT_SCHEMA_VERSION, **d}
        d["replan_count"] = len(self.replans)
        d["collision_count"] = len(self.collisions)
        d["meets_requirement"] = self.odometer_m >= self.requirement_m
        return _clean(d)

    def summary(self) -> str:
        h = self.hidden
        return (f"verdict {self.verdict} ({'PASS' if self.passed else 'FAIL'}): {self.reason}; "
                f"odometer {self.odometer_m:.1f} m of {self.requirement_m:.0f} m required "
                f"(plan {self.planned_length_m:.1f} m); {len(self.replans)} replans; hidden "
                f"obstacles placed {h.get('placed', 0)}, met {h.get('met', 0)}, detected "
                f"{h.get('detected', 0)}, avoided {h.get('avoided', 0)}; collisions "
                f"{len(self.collisions)}; max tilt {self.max_tilt_deg:.1f} deg; sim "
                f"{self.sim_time_s:.0f} s in {self.wall_time_s:.1f} s wall "
                f"({self.real_time_factor:.0f}x real time)")

    def write(self, path: str | Path) -> Path:
        """Write ``report.json`` atomically."""
        return atomic_write_json(path, self.to_dict())


def write_track(path: str | Path, steps: StepLog, rays: RayLog, routes: list[Route]) -> Path:
    """Per-step columns, rays and routes as one ``.npz`` (atomically), for later logging."""
    cols: dict[str, np.ndarray] = {f"step_{k}": v for k, v in steps.arrays().items()}
    cols.update({f"ray_{k}": v for k, v in rays.arrays().items()})
    for i, r in enumerate(routes):
        cols[f"route_{i:03d}_xy_m"] = np.asarray(r.polyline_xy_m)
    cols["route_t_s"] = np.array([r.t_s for r in routes])
    return atomic_write_with(path, lambda tmp: np.savez_compressed(tmp, **cols))


# ---- the rules and sections of the report --------------------------------------------------
def mission_passed(goal_reached: bool, odometer_m: float, requirement_m: float,
                   collisions: int) -> bool:
    """The pass rule: the goal reached, the odometer at least the requirement (the traverse
    the mission asked for), and no rock touched."""
    return bool(goal_reached and odometer_m >= requirement_m and collisions == 0)


def verdict_reason(reason: str, goal_reached: bool, passed: bool, odometer_m: float,
                   requirement_m: float) -> str:
    """The report's reason: the stop rule's, and why a reached goal is still no pass when
    the odometer fell short."""
    if goal_reached and not passed and odometer_m < requirement_m:
        return (f"{reason}; but odometer {odometer_m:.1f} m < requirement "
                f"{requirement_m:.0f} m")
    return reason


class RockLedger:
    """Truth attribution of the arena's rocks, for the report only (the rover's software sees
    only points): when each rock first came within sensor range (met) and was first hit by a
    ray above the obstacle threshold (detected, a ``Detection``), and the contacts
    (``Collision``). ``hidden``, ``placed``, ``on_route``: per-rock flags."""

    def __init__(self, rocks: Rocks, hidden: np.ndarray, placed: np.ndarray,
                 on_route: np.ndarray, range_m: float, ground_z_m: np.ndarray | None = None,
                 view_class: Any = None) -> None:
        self.rocks = rocks
        self.hidden, self.placed, self.on_route = hidden, placed, on_route
        self.range_m = float(range_m)
        self.first_met = np.full(len(rocks), np.nan)
        self.first_det = np.full(len(rocks), np.nan)
        self.first_hit = np.full(len(rocks), np.nan)  # any ray hit, above the threshold or not
        # Best view class so far (0 in view, 1 blind zone, 2 outside; 3: never within range).
        self.best_view = np.full(len(rocks), 3, dtype=np.int8)
        self._radius = rocks.diameter_m / 2.0
        self._ground = (np.zeros(len(rocks)) if ground_z_m is None
                        else np.asarray(ground_z_m, dtype=np.float64))
        self._view_class = view_class
        self.detections: list[Detection] = []
        self.collisions: list[Collision] = []

    def scanned(self, t_s: float, x_m: float, y_m: float, hit_rocks: np.ndarray) -> None:
        """A scan from ``(x, y)`` at ``t_s``; ``hit_rocks``: rock index of each obstacle ray
        that hit a rock geom (-1: not one of the arena's rocks)."""
        r = self.rocks
        d = np.hypot(r.x_m - x_m, r.y_m - y_m) - self._radius
        met = np.isnan(self.first_met) & (d <= self.range_m)
        self.first_met[met] = t_s
        for i in np.unique(hit_rocks):
            if i >= 0 and np.isnan(self.first_det[i]):
                self.first_det[i] = t_s
                self.detections.append(Detection(
                    t_s, int(i), float(r.x_m[i]), float(r.y_m[i]), float(r.diameter_m[i]),
                    float(r.height_m[i]), float(max(d[i], 0.0)), [x_m, y_m],
                    bool(self.hidden[i]), bool(self.placed[i]), bool(self.on_route[i])))

    def hit(self, t_s: float, rock_ids: np.ndarray) -> None:
        """Rays of a scan at ``t_s`` hit rocks ``rock_ids`` (indices; -1 ignored), at any
        height."""
        ids = np.unique(rock_ids)
        ids = ids[ids >= 0]
        fresh = ids[np.isnan(self.first_hit[ids])]
        self.first_hit[fresh] = t_s

    def viewed(self, cam_xyz_m: np.ndarray, cam_rot: np.ndarray) -> None:
        """A scan by a camera at ``cam_xyz_m`` (rotation ``cam_rot``): where each rock within
        range stood in its view (``view_class``, the sensor's), the best kept per rock. A rock
        is judged by its top and by the point of its flank facing the camera at half its
        height."""
        if self._view_class is None or not len(self.rocks):
            return
        r = self.rocks
        dx, dy = r.x_m - cam_xyz_m[0], r.y_m - cam_xyz_m[1]
        dist = np.hypot(dx, dy)
        # Rocks already in view once need no more looking at.
        near = np.flatnonzero((dist - self._radius <= self.range_m) & (self.best_view > 0))
        if not len(near):
            return
        d = np.maximum(dist[near], 1e-9)
        k = len(near)
        pts = np.empty((2 * k, 3))
        pts[:k, 0], pts[:k, 1] = r.x_m[near], r.y_m[near]
        pts[:k, 2] = self._ground[near] + r.height_m[near]
        pts[k:, 0] = r.x_m[near] - dx[near] / d * self._radius[near]
        pts[k:, 1] = r.y_m[near] - dy[near] / d * self._radius[near]
        pts[k:, 2] = self._ground[near] + 0.5 * r.height_m[near]
        cls = self._view_class(cam_xyz_m, cam_rot, pts)
        self.best_view[near] = np.minimum(self.best_view[near], np.minimum(cls[:k], cls[k:]))

    def visibility(self, i: int) -> str:
        """What the cameras had of rock ``i`` so far (see ``VISIBILITY``)."""
        if np.isfinite(self.first_det[i]):
            return "seen"
        if np.isfinite(self.first_hit[i]):
            return "under_threshold"
        return ("occluded", "blind_zone", "outside_fov", "outside_fov")[int(self.best_view[i])]

    def touched(self, t_s: float, x_m: float, y_m: float,
                rock_ids: list[int]) -> list[Collision]:
        """Record contacts with rocks ``rock_ids`` (indices) now; returns the new records."""
        r = self.rocks
        new = [Collision(t_s, i, float(r.x_m[i]), float(r.y_m[i]), float(r.diameter_m[i]),
                         float(r.height_m[i]), bool(self.hidden[i]),
                         bool(np.isfinite(self.first_det[i])), [x_m, y_m], self.visibility(i))
               for i in rock_ids]
        self.collisions.extend(new)
        return new

    def visibility_section(self) -> dict[str, Any]:
        """``report.contacts_by_visibility``: the rocks touched by what the cameras had of
        them before contact (``VISIBILITY``), and how many of them were in the field of view
        in at least one scan."""
        by = {k: 0 for k in VISIBILITY}
        for c in self.collisions:
            by[c.visibility or self.visibility(c.rock)] += 1
        # Hidden on-route rocks that came within range but were never detected, and why.
        met = dict.fromkeys(VISIBILITY[1:], 0)
        for i in np.flatnonzero(self.hidden & self.on_route & np.isfinite(self.first_met)
                                & ~np.isfinite(self.first_det)):
            met[self.visibility(int(i))] += 1
        return {"by_visibility": by,
                "in_view_before_contact": by["seen"] + by["under_threshold"] + by["occluded"],
                "never_seen": sum(by.values()) - by["seen"],
                "hidden_met_never_seen": met,
                "definitions": VISIBILITY_NOTES}

    def hidden_section(self, placed_arc_m: np.ndarray, goal_reached: bool,
                       final_dist_to_goal_m: float, goal_xy_m: np.ndarray) -> dict[str, Any]:
        """``report.hidden``: counts of the hidden rocks met, detected and avoided."""
        r = self.rocks
        hidden, placed = self.hidden, self.placed
        touched = np.zeros(len(r), bool)
        for c in self.collisions:
            touched[c.rock] = True
        dist_goal_rock = np.hypot(r.x_m - goal_xy_m[0], r.y_m - goal_xy_m[1])
        passed_by = goal_reached | (final_dist_to_goal_m < dist_goal_rock - PASSED_BY_M)
        target = hidden & self.on_route
        avoided = target & ~touched & passed_by
        met, det = np.isfinite(self.first_met), np.isfinite(self.first_det)
        return {
            "placed": int(placed.sum()),
            "placed_arc_m": np.round(placed_arc_m, DECIMALS).tolist(),
            "hidden_rocks_total": int(hidden.sum()),
            "hidden_on_route": int(target.sum()),
            "met": int((target & met).sum()),
            "detected": int((target & det).sum()),
            "avoided": int(avoided.sum()),
            "placed_detected": int((placed & det).sum()),
            "placed_avoided": int((placed & avoided).sum()),
            "hidden_met_anywhere": int((hidden & met).sum()),
            "hidden_detected_anywhere": int((hidden & det).sum()),
            "definitions": {
                "hidden": "rock geom whose centre cell is free in the planner's rover map "
                          "(too small for orbit, or missed), or placed on the route",
                "on_route": "the planned route passes within the rover's half-width of it",
                "met": "hidden on-route rock came within sensor range",
                "detected": "hidden on-route rock hit by a sensor ray above the threshold",
                "avoided": "hidden on-route rock never touched and left behind",
            },
        }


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
