"""Mission replay: every stage of a mission logged with rerun (0.41, pinned) to one ``.rrd``.

This is the only module that imports rerun. A reviewer opens one file and sees, in order, how
the plan was made and how the rover drove it:

- ``/orbit/**`` (2-D, static): the orbital image; detected hazards and, as a separate layer,
  the truth hazards; the pit outline and its rim goals; LZ candidates (viable / rejected); the
  lander and rover configuration spaces; the final LZ disc, route and goal; with terrain, the
  slope layer (``/orbit/terrain/slope``: bins up to the plan's limit, beyond it, walls), the
  viewshed of the goal's camera over the pit (``/orbit/terrain/viewshed``), the vantages by
  view and the route coloured by the slope under it.
- timeline ``iteration`` (SA only): each iteration's candidate start, goal and grid path on the
  map (``/orbit/sa/**``, green accepted, red rejected) and the energies as time series
  (``/optimize/**``: candidate, current, best - the paper's Figs. 5 and 6).
- timeline ``sim_time`` (duration, s): ``/sim/world/**`` in 3-D, site metres ENU (the MuJoCo
  world frame): the truth terrain as a decimated ``Mesh3D`` coloured by the orbital image, the
  rover pose and body, its track, sensor rays, hidden rocks when first detected, each route
  (planned and replanned); ``/sim/plots/**``: odometer against the requirement, speed, tilt,
  distance to goal; ``/events/**``: replans, detections, verdict as ``TextLog``.

The arrays it logs, and the views' defaults, come from ``sim.replay_data`` (no rerun there):
map overlays are shifted half a pixel to rerun's image coordinates (``map_xy``).

Long series go in with ``send_columns`` (one call per entity, after the run, from the recorded
arrays), so recording costs milliseconds, not a per-step ``log``; masks are ``SegmentationImage``
(run-length friendly, the file's LZ4 squeezes them), the image a JPEG.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from planner.core.atomic import atomic_path
from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.core.raster import to_uint8
from sim import replay_terrain as rt_
from sim.replay_data import (
    ReplanEvent,
    ReplayOptions,
    SimLog,
    Terrain,
    ViewDefaults,
    closed,
    finite_or_nan,
    map_xy,
    plan_recording_id,
    rc_xy,
    rows_for,
    sim_bounds,
    sim_log_from,
    terrain_mesh,
    terrain_of,
    view_defaults,
    with_z,
    yaw_quat_xyzw,
)

# The replay's public names, whichever module holds them.
__all__ = ["APP_ID", "CLS_DETECTED", "CLS_FREE", "CLS_LANDER", "CLS_ROVER", "CLS_TRUTH",
           "T_ITER", "T_SIM", "ReplanEvent", "ReplayOptions", "SimLog", "Terrain",
           "ViewDefaults", "blueprint", "log_final_plan", "log_optimization", "log_orbit_map",
           "log_simulation", "plan_recording_id", "record_mission", "sim_log_from",
           "terrain_mesh", "view_defaults"]

if TYPE_CHECKING:
    from planner.mission import Plan

APP_ID = "rover-mission"
T_ITER = "iteration"
T_SIM = "sim_time"

# Class ids of the map masks (one AnnotationContext on /orbit colours them all). Class 0 is
# free ground: fully transparent, so the image shows through everywhere no layer claims. The
# C-spaces are faint (they cover much of the map), the hazards strong.
CLS_FREE, CLS_DETECTED, CLS_TRUTH, CLS_LANDER, CLS_ROVER = 0, 1, 2, 3, 4
_ANNOTATIONS = [
    (CLS_FREE, "free ground", (0, 0, 0, 0)),
    (CLS_DETECTED, "detected hazard", (255, 40, 40, 170)),
    (CLS_TRUTH, "truth hazard", (255, 170, 0, 140)),
    (CLS_LANDER, "lander C-space obstacle", (190, 90, 255, 45)),
    (CLS_ROVER, "rover C-space obstacle", (60, 140, 255, 70)),
    *rt_.ANNOTATIONS,  # the terrain layers' classes
]
GREEN, RED, YELLOW, CYAN, BLUE, WHITE = ((40, 220, 60), (235, 50, 50), (255, 220, 0),
                                         (0, 220, 255), (90, 150, 255), (240, 240, 240))
GREY, ORANGE, MAGENTA = (150, 150, 150), (255, 140, 0), (255, 0, 200)
# Points are drawn opaque (an alpha only darkens them), so faint means a colour near the
# image's own greys: LZ candidates viable white, rejected mid-grey.
VIABLE, REJECTED = (250, 250, 250), (105, 105, 105)
LZ_CIRCLE_VERTICES = 72

# Chassis box of models/rover.xml (half sizes and offset above the chassis origin, m). The
# replay draws the body without loading MuJoCo; keep in step with the model.
ROVER_HALF_SIZES_M = (0.40, 0.30, 0.11)
ROVER_BOX_OFFSET_M = (0.0, 0.0, 0.14)


# --------------------------------------------------------------------------------------------
# stage: orbit map


def log_orbit_map(rec: rr.RecordingStream, plan: Plan, image: np.ndarray,
                  scene: Any | None = None, *, include_truth: bool = True,
                  opts: ReplayOptions | None = None) -> None:
    """Static 2-D layers under ``/orbit``: image, hazards (detected, truth), pit and rim goals,
    LZ candidates, configuration spaces, the final LZ-route-goal."""
    opts = opts or ReplayOptions()
    frame: GridFrame = plan.frame
    img = np.asarray(image)
    if img.shape[:2] != frame.shape:
        raise InputError(f"image: shape {img.shape[:2]} does not match the plan's grid "
                         f"{frame.shape}")
    img8 = img if img.dtype == np.uint8 else to_uint8(img)
    rec.log("/orbit", rr.AnnotationContext(_ANNOTATIONS), static=True)
    rec.log("/orbit/image", rr.Image(img8).compress(jpeg_quality=opts.jpeg_quality),
            static=True)

    def mask(path: str, m: np.ndarray, cls: int, order: float) -> None:
        seg = np.asarray(m, dtype=bool).astype(np.uint8) * np.uint8(cls)
        rec.log(path, rr.SegmentationImage(seg, draw_order=order), static=True)

    # Bottom to top: the wide C-spaces, the truth, then what the planner detected (so a truth
    # hazard left showing in orange is one the detector missed).
    mask("/orbit/cspace/lander", plan.lander_obstacle, CLS_LANDER, 1.0)
    mask("/orbit/cspace/rover", plan.rover_obstacle, CLS_ROVER, 2.0)
    if scene is not None and include_truth:
        mask("/orbit/hazards/truth", scene.hazard_mask, CLS_TRUTH, 3.0)
    mask("/orbit/hazards/detected", plan.hazards.occupancy, CLS_DETECTED, 4.0)
    if scene is not None and include_truth:
        pit_truth = getattr(scene, "pit", None)
        if pit_truth is not None and getattr(pit_truth, "outline_px", None) is not None:
            rec.log("/orbit/truth/pit_outline",
                    rr.LineStrips2D([closed(map_xy(pit_truth.outline_px))], colors=[ORANGE],
                                    radii=[-1.5]), static=True)

    pit = plan.pit
    rec.log("/orbit/pit/outline", rr.LineStrips2D([closed(map_xy(pit.outline_px))],
                                                  colors=[MAGENTA], radii=[-1.5]), static=True)
    rec.log("/orbit/pit/rim_goals", rr.Points2D(rc_xy(plan.rim_goals_rc), colors=[BLUE],
                                                radii=[-1.5]), static=True)
    c = plan.candidates
    rec.log("/orbit/candidates/viable", rr.Points2D(map_xy(c.px[c.viable]), colors=[VIABLE],
                                                    radii=[-1.0]), static=True)
    rec.log("/orbit/candidates/rejected", rr.Points2D(map_xy(c.px[~c.viable]),
                                                      colors=[REJECTED], radii=[-0.6]),
            static=True)
    log_terrain(rec, plan)
    log_final_plan(rec, plan)


def log_terrain(rec: rr.RecordingStream, plan: Plan) -> None:
    """The terrain layers (``/orbit/terrain/**``, arrays from ``sim.replay_terrain``): the
    slope layer, the viewshed of the goal's camera over the pit, the vantages coloured by
    their view, the route coloured by the slope under it. Nothing without terrain."""
    layers = plan.terrain
    if layers is None:
        return
    rec.log("/orbit/terrain/slope", rr.SegmentationImage(
        rt_.slope_classes(layers.rover_slope_deg, layers.slope_limit_deg, layers.wall),
        draw_order=2.5), static=True)
    seen = rt_.goal_viewshed(plan)
    if seen is not None:
        v = plan.goals.vantages
        rec.log("/orbit/terrain/viewshed", rr.SegmentationImage(seen, draw_order=4.5),
                static=True)
        rec.log("/orbit/pit/vantages", rr.Points2D(
            rc_xy(v.cells_rc), colors=rt_.vantage_colours(v.view, v.ok, CYAN, GREY),
            radii=[-1.2], labels=[f"view {x:.2f}" for x in v.view]), static=True)
    route = rt_.route_slope_strips(plan)
    if route is not None:
        strips, rgb, worst = route
        rec.log("/orbit/plan/route_slope", rr.LineStrips2D(strips, colors=rgb, radii=[-2.0]),
                static=True)
        rec.log("/orbit/plan/worst_slope", rr.Points2D(
            worst, radii=[-6.0], colors=[MAGENTA],
            labels=[f"worst slope {plan.route_terrain.worst_slope_deg:.1f} deg"]), static=True)


def log_final_plan(rec: rr.RecordingStream, plan: Plan) -> None:
    """The chosen LZ (its centre and the lander's footprint circle), waypoint route, grid path
    and goal."""
    b = plan.best
    r_px = plan.config.lander.diameter_m / 2.0 / plan.frame.mpp
    lz = rc_xy(np.array(b.start_rc))
    rec.log("/orbit/plan/lz", rr.Points2D(lz, radii=[-5.0], colors=[GREEN], labels=["LZ"]),
            static=True)
    ang = np.linspace(0.0, 2.0 * np.pi, LZ_CIRCLE_VERTICES, endpoint=False)
    circle = lz + r_px * np.stack([np.cos(ang), np.sin(ang)], axis=1).astype(np.float32)
    rec.log("/orbit/plan/lz_footprint", rr.LineStrips2D([closed(circle)], colors=[GREEN],
                                                        radii=[-1.5]), static=True)
    rec.log("/orbit/plan/goal", rr.Points2D(rc_xy(np.array(b.goal_rc)), radii=[-6.0],
                                            colors=[CYAN], labels=["goal"]), static=True)
    rec.log("/orbit/plan/grid_path", rr.LineStrips2D([rc_xy(b.path_rc)], colors=[GREY],
                                                     radii=[-1.0]), static=True)
    rec.log("/orbit/plan/route", rr.LineStrips2D(
        [rc_xy(b.polyline_rc)], colors=[GREEN], radii=[-2.5],
        labels=[f"{b.polyline_length_m:.1f} m"]), static=True)


# --------------------------------------------------------------------------------------------
# stage: optimisation


def log_optimization(rec: rr.RecordingStream, plan: Plan) -> int:
    """SA iterations on the ``iteration`` timeline (map paths and energy series); returns the
    number of iterations logged (0 for optimisers without a trace)."""
    opt = plan.optimizer
    trace = list(opt.trace or [])
    req = plan.config.requirement_m
    # Its own entity: static rows shadow an entity's temporal rows, and the SA events below
    # are temporal (on one path, the viewer's event log showed neither).
    rec.log("/events/plan/summary", rr.TextLog(
        f"plan: optimizer {opt.name}, {opt.evaluations} paths evaluated; {plan.summary()}",
        level="INFO"), static=True)
    if not trace:
        return 0
    n = len(trace)
    it = np.array([t["iteration"] for t in trace], dtype=np.int64)
    idx = [rr.TimeColumn(T_ITER, sequence=it)]
    acc = np.array([bool(t["accepted"]) for t in trace])
    colors = np.where(acc[:, None], np.array(GREEN), np.array(RED)).astype(np.uint8)

    paths = list(opt.trace_paths or [])
    if len(paths) == n:
        # An unreachable candidate has no path: a single point at its start keeps one row per
        # iteration.
        strips = [(rc_xy(p) if p is not None and len(p)
                   else rc_xy(np.array(trace[i]["candidate_start_rc"])))
                  for i, p in enumerate(paths)]
        rec.send_columns("/orbit/sa/path", idx,
                         rr.LineStrips2D.columns(strips=strips, colors=colors))
    starts = rc_xy(np.array([t["candidate_start_rc"] for t in trace]))
    goals = rc_xy(np.array([t["candidate_goal_rc"] for t in trace]))
    rec.send_columns("/orbit/sa/start", idx, rr.Points2D.columns(positions=starts, colors=colors))
    rec.send_columns("/orbit/sa/goal", idx, rr.Points2D.columns(positions=goals, colors=colors))

    cand = finite_or_nan([t["candidate_energy"] for t in trace])
    series = {
        "candidate": (cand, GREY),
        "current": (finite_or_nan([t["current_energy"] for t in trace]), ORANGE),
        "best": (finite_or_nan([t["best_energy"] for t in trace]), GREEN),
    }
    for name, (vals, col) in series.items():
        path = f"/optimize/energy/{name}"
        rec.log(path, rr.SeriesLines(colors=[col], names=[name]), static=True)
        rec.send_columns(path, idx, rr.Scalars.columns(scalars=vals))
    # Accepted and rejected moves as two point series over the candidate energy (Fig. 6).
    for name, sel, col in (("accepted", acc, GREEN), ("rejected", ~acc, RED)):
        path = f"/optimize/energy/{name}"
        rec.log(path, rr.SeriesPoints(colors=[col], names=[name]), static=True)
        rec.send_columns(path, [rr.TimeColumn(T_ITER, sequence=it[sel])],
                         rr.Scalars.columns(scalars=cand[sel]))
    length = finite_or_nan([t["candidate_length_m"] for t in trace])
    rec.log("/optimize/length/candidate", rr.SeriesLines(colors=[GREY], names=["candidate"]),
            static=True)
    rec.send_columns("/optimize/length/candidate", idx, rr.Scalars.columns(scalars=length))
    rec.log("/optimize/length/requirement",
            rr.SeriesLines(colors=[WHITE], names=[f"{req:g} m"]), static=True)
    rec.send_columns("/optimize/length/requirement", [rr.TimeColumn(T_ITER, sequence=it)],
                     rr.Scalars.columns(scalars=np.full(n, req)))
    temp = np.array([t["temperature_m"] for t in trace], dtype=np.float64)
    rec.log("/optimize/temperature", rr.SeriesLines(colors=[CYAN], names=["T (m)"]),
            static=True)
    rec.send_columns("/optimize/temperature", idx, rr.Scalars.columns(scalars=temp))

    # Text events: each new best.
    best = np.array([t["best_energy"] for t in trace], dtype=np.float64)
    prev = np.concatenate([[np.inf], best[:-1]])
    for i in np.flatnonzero(best < prev):
        rec.set_time(T_ITER, sequence=int(it[i]))
        t = trace[i]
        rec.log("/events/plan", rr.TextLog(
            f"SA iteration {t['iteration']}: new best, length {t['candidate_length_m']:.1f} m, "
            f"energy {t['best_energy']:.2f} m", level="INFO"))
    rec.reset_time()
    return n


# --------------------------------------------------------------------------------------------
# stage: simulation


def log_simulation(rec: rr.RecordingStream, plan: Plan, sim: SimLog, scene: Any | None = None,
                   image: np.ndarray | None = None, *,
                   opts: ReplayOptions | None = None) -> None:
    """The drive on the ``sim_time`` timeline: 3-D world, map overlay, plots, events."""
    opts = opts or ReplayOptions()
    n = sim.steps
    req = plan.config.requirement_m
    t = sim.time_s
    idx = [rr.TimeColumn(T_SIM, duration=t)]
    terrain = terrain_of(scene, sim)
    rec.log("/sim/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    if terrain is not None and image is not None:
        mesh = terrain_mesh(terrain, image, plan.frame,
                            sim_bounds(plan, sim, opts.terrain_margin_m), opts)
        rec.log("/sim/world/terrain", rr.Mesh3D(
            vertex_positions=mesh["vertex_positions"], triangle_indices=mesh["triangle_indices"],
            vertex_colors=mesh["vertex_colors"]), static=True)
    # Lines in ui points (negative radii): a 0.1 m line vanishes from the overview's distance.
    rec.log("/sim/world/plan", rr.LineStrips3D([with_z(terrain, plan.waypoints_m)],
                                               colors=[GREEN], radii=[-1.0]),
            static=True)

    if n:
        xyz = sim.xyz_m.astype(np.float32)
        rec.send_columns("/sim/world/rover", idx, rr.Transform3D.columns(
            translation=xyz, quaternion=yaw_quat_xyzw(sim.yaw_rad)))
        rec.log("/sim/world/rover/body", rr.Boxes3D(
            half_sizes=[ROVER_HALF_SIZES_M], centers=[ROVER_BOX_OFFSET_M], colors=[WHITE],
            fill_mode=rr.components.FillMode.Solid), static=True)
        # The track grows: each row holds the track so far (decimated), so latest-at shows the
        # drive up to the time cursor without a time-range blueprint.
        rows = rows_for(n, opts.track_rows)
        stride = max(1, math.ceil(n / opts.track_points))
        selections = []
        for k in rows:
            sel = np.arange(0, k + 1, stride)
            selections.append(sel if sel[-1] == k else np.append(sel, k))
        rec.send_columns("/sim/world/track", [rr.TimeColumn(T_SIM, duration=t[rows])],
                         rr.LineStrips3D.columns(
                             strips=[xyz[sel] + np.float32([0, 0, 0.05]) for sel in selections]))
        rec.log("/sim/world/track", rr.LineStrips3D.from_fields(colors=[YELLOW], radii=[-1.5]),
                static=True)
        # On the map too: the rover's pixel position every step, and the same growing track.
        rover_px = map_xy(plan.frame.m_to_px(sim.xyz_m[:, :2]))
        rec.send_columns("/orbit/sim/rover", idx, rr.Points2D.columns(positions=rover_px))
        # Drawn over the plan's lines and points (rerun's defaults: lines 20, points 30).
        rec.log("/orbit/sim/rover", rr.Points2D.from_fields(colors=[YELLOW], radii=[-4.0],
                                                            draw_order=41.0), static=True)
        rec.send_columns("/orbit/sim/track", [rr.TimeColumn(T_SIM, duration=t[rows])],
                         rr.LineStrips2D.columns(strips=[rover_px[sel] for sel in selections]))
        rec.log("/orbit/sim/track", rr.LineStrips2D.from_fields(colors=[YELLOW], radii=[-1.5],
                                                                draw_order=40.0), static=True)

        plots = {
            "odometer/driven": (sim.odometer_m, YELLOW, "odometer (m)"),
            "speed": (sim.speed_m_s, CYAN, "speed (m/s)"),
            "tilt": (np.degrees(sim.tilt_rad), ORANGE, "tilt (deg)"),
            "distance_to_goal": (sim.distance_to_goal_m, GREEN, "distance to goal (m)"),
        }
        for name, (vals, col, label) in plots.items():
            path = f"/sim/plots/{name}"
            rec.log(path, rr.SeriesLines(colors=[col], names=[label]), static=True)
            rec.send_columns(path, idx, rr.Scalars.columns(scalars=vals))
        path = "/sim/plots/odometer/requirement"
        rec.log(path, rr.SeriesLines(colors=[WHITE], names=[f"requirement {req:g} m"]),
                static=True)
        rec.send_columns(path, [rr.TimeColumn(T_SIM, duration=[t[0], t[-1]])],
                         rr.Scalars.columns(scalars=[req, req]))

    # Routes: the plan the drive started on, then one row per replan (latest-at = the route
    # being followed).
    if sim.routes_xy_m:
        rec.send_columns("/sim/world/route", [rr.TimeColumn(T_SIM, duration=sim.route_time_s)],
                         rr.LineStrips3D.columns(
                             strips=[with_z(terrain, p) for p in sim.routes_xy_m]))
        rec.log("/sim/world/route", rr.LineStrips3D.from_fields(colors=[CYAN], radii=[-1.0]),
                static=True)

    # Rays at the simulator's reduced rate: one row per scan, one strip per ray that hit.
    k = len(sim.rays_time_s)
    if k:
        pts = np.asarray(sim.rays_points_m, dtype=np.float32)
        org = np.asarray(sim.rays_origin_m, dtype=np.float32)
        hit = np.all(np.isfinite(pts), axis=2)
        scan, ray = np.nonzero(hit)
        seg = np.stack([org[scan], pts[scan, ray]], axis=1)
        rec.send_columns("/sim/world/rays", [rr.TimeColumn(T_SIM, duration=sim.rays_time_s)],
                         rr.LineStrips3D.columns(strips=seg).partition(hit.sum(axis=1)))
        rec.log("/sim/world/rays", rr.LineStrips3D.from_fields(colors=[(255, 80, 80, 90)],
                                                             radii=[0.01]), static=True)

    # Rocks at first detection; each row holds every rock detected so far (they stay on
    # screen). Half-buried ellipsoids as in the arena: centre at ground, semi-axes d/2, d/2, h.
    nd = len(sim.detect_time_s)
    if nd:
        order = np.argsort(sim.detect_time_s, kind="stable")
        dt = np.asarray(sim.detect_time_s, dtype=np.float64)[order]
        xy = np.asarray(sim.detect_xy_m, dtype=np.float64).reshape(-1, 2)[order]
        c = with_z(terrain, xy, 0.0)
        d = np.asarray(sim.detect_diameter_m, dtype=np.float32)[order]
        h = np.asarray(sim.detect_height_m, dtype=np.float32)[order]
        hid = np.asarray(sim.detect_hidden, dtype=bool).reshape(-1)
        hid = hid[order] if len(hid) == nd else np.ones(nd, bool)
        half = np.stack([d / 2, d / 2, h], axis=1)
        col = np.where(hid[:, None], np.array(RED), np.array(ORANGE)).astype(np.uint8)
        take = np.concatenate([np.arange(i + 1) for i in range(nd)])
        rec.send_columns("/sim/world/rocks", [rr.TimeColumn(T_SIM, duration=dt)],
                         rr.Ellipsoids3D.columns(centers=c[take], half_sizes=half[take],
                                                 colors=col[take])
                         .partition(np.arange(1, nd + 1)))
        rec.log("/sim/world/rocks", rr.Ellipsoids3D.from_fields(
            fill_mode=rr.components.FillMode.Solid), static=True)
        rec.send_columns("/events/sim", [rr.TimeColumn(T_SIM, duration=dt)], rr.TextLog.columns(
            text=[f"rock detected ({'hidden' if hid[i] else 'mapped'}): d {d[i]:.2f} m, "
                  f"h {h[i]:.2f} m at ({c[i, 0]:.1f}, {c[i, 1]:.1f}) m" for i in range(nd)],
            level=["INFO"] * nd))

    for r in sim.replans:
        rec.set_time(T_SIM, duration=r.time_s)
        why = f" ({r.reason})" if r.reason else ""
        rec.log("/events/sim", rr.TextLog(
            f"replan at ({r.xy_m[0]:.1f}, {r.xy_m[1]:.1f}) m{why}: remaining route "
            f"{r.old_remaining_m:.1f} m -> {r.new_remaining_m:.1f} m", level="WARN"))
    if sim.verdict:
        rec.set_time(T_SIM, duration=float(t[-1]) if n else 0.0)
        level = "INFO" if sim.verdict_ok in (None, True) else "ERROR"
        rec.log("/events/sim", rr.TextLog(f"verdict: {sim.verdict}", level=level))
    rec.reset_time()


# --------------------------------------------------------------------------------------------
# layout and the facade


def blueprint(with_sim: bool, with_trace: bool = True,
              views: ViewDefaults | None = None) -> rrb.Blueprint:
    """Map (2-D) and events on the left; the 3-D drive and its plots (a grid of four, the SA
    plots in further tabs) on the right, or the SA plots alone for a plan. The side panels
    start collapsed; the time panel is on ``sim_time`` with a drive, else on ``iteration``.

    A 0.41 blueprint holds no time cursor, and a file opens playing from its start (the 3-D
    view a bare strip, the plots empty); so the time panel follows the newest data instead,
    which puts the cursor on the end of the drive (or the last SA iteration): the whole track,
    every rock met, the route followed last. The plots' time axes span the whole drive."""
    views = views or ViewDefaults()

    def axis(rng: tuple[float, float] | None, unit: str) -> rrb.TimeAxis | None:
        # The whole range, not the viewer's default window around the (followed) cursor.
        if rng is None:
            return None
        lo, hi = (rr.TimeRangeBoundary.absolute(**{unit: v}) for v in rng)
        return rrb.TimeAxis(view_range=rr.TimeRange(start=lo, end=hi))

    def plot(origin: str, name: str, rng: tuple[float, float] | None, unit: str
             ) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(origin=origin, name=name, axis_x=axis(rng, unit))

    it = views.iterations
    sa = [plot("/optimize/energy", "SA energy (m)", it, "seq"),
          plot("/optimize/length", "SA candidate length (m)", it, "seq")]
    bounds = None
    if views.map_bounds_px is not None:
        x0, x1, y0, y1 = views.map_bounds_px
        bounds = rrb.VisualBounds2D(x_range=[x0, x1], y_range=[y0, y1])
    left = rrb.Vertical(rrb.Spatial2DView(origin="/orbit", name="Orbit map",
                                          visual_bounds=bounds),
                        rrb.TextLogView(origin="/events", name="Events"), row_shares=[4, 1])
    if with_sim:
        eye = None
        if views.eye_position_m is not None:
            eye = rrb.EyeControls3D(position=views.eye_position_m,
                                    look_target=views.eye_target_m, eye_up=[0.0, 0.0, 1.0])
        ds = views.drive_s
        drive = rrb.Grid(plot("/sim/plots/odometer", "Odometer (m)", ds, "seconds"),
                         plot("/sim/plots/distance_to_goal", "Distance to goal (m)", ds,
                              "seconds"),
                         plot("/sim/plots/speed", "Speed (m/s)", ds, "seconds"),
                         plot("/sim/plots/tilt", "Tilt (deg)", ds, "seconds"),
                         grid_columns=2, name="Drive plots")
        right = rrb.Vertical(rrb.Spatial3DView(origin="/sim/world", name="Drive (3-D)",
                                               eye_controls=eye),
                             rrb.Tabs(drive, *(sa if with_trace else [])), row_shares=[1, 1])
        layout = rrb.Horizontal(left, right, column_shares=[1, 1])
    elif with_trace:
        layout = rrb.Horizontal(left, rrb.Vertical(*sa), column_shares=[1, 1])
    else:
        layout = left
    return rrb.Blueprint(layout, rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(timeline=T_SIM if with_sim else T_ITER, state="collapsed",
                                       play_state="following"),
                         collapse_panels=False)


def record_mission(path: str | Path, plan: Plan, image: np.ndarray, scene: Any | None = None,
                   sim: Any | None = None, *, include_truth: bool = True,
                   opts: ReplayOptions | None = None, recording_id: str | None = None) -> Path:
    """Write the mission replay to ``path`` (``.rrd``) atomically and return the path.

    ``plan`` from ``plan_mission``; ``image`` the orbital image it was made from; ``scene`` the
    truth (for the truth hazard layer and the 3-D terrain); ``sim`` a simulation result (or a
    :class:`SimLog`); ``recording_id`` the viewer's recording id (give a plan's replays
    :func:`plan_recording_id` of its document to have them merge; default a fresh one).
    Headless: nothing is spawned or served.
    """
    target = Path(path)
    if target.suffix != ".rrd":
        raise InputError(f"replay path {target}: expected a file name ending in .rrd")
    if recording_id is not None and (not isinstance(recording_id, str) or not recording_id):
        raise InputError(f"recording_id: expected a non-empty string, got {recording_id!r}")
    log = None if sim is None else sim_log_from(sim)
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id, send_properties=False)
    # No wall-clock timelines: the file is a function of the inputs (bar its recording id).
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    views = view_defaults(plan, log)
    with atomic_path(target) as tmp:
        rec.save(str(tmp))
        rec.send_blueprint(blueprint(log is not None, bool(plan.optimizer.trace), views))
        log_orbit_map(rec, plan, image, scene, include_truth=include_truth, opts=opts)
        log_optimization(rec, plan)
        if log is not None:
            log_simulation(rec, plan, log, scene, image, opts=opts)
        rec.flush()
        rec.disconnect()
    return target
