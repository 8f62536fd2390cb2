"""The replay's drive, on the ``sim_time`` timeline (duration, s): ``/sim/world/**`` in 3-D,
site metres ENU (the MuJoCo world frame): the truth terrain as a decimated ``Mesh3D`` coloured
by the orbital image, the rover pose and body, its track, sensor rays, hidden rocks when first
detected, each route (planned and replanned); the rover and its track on the map too;
``/sim/plots/**``: odometer against the requirement, speed, tilt, distance to goal;
``/events/**``: replans, detections, verdict as ``TextLog``.

Long series go in with ``send_columns`` (one call per entity, after the run, from the recorded
arrays), so recording costs milliseconds, not a per-step ``log``."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import rerun as rr

from sim.replay.data import (
    ReplayOptions,
    SimLog,
    map_xy,
    rows_for,
    sim_bounds,
    terrain_mesh,
    terrain_of,
    with_z,
    yaw_quat_xyzw,
)
from sim.replay.style import (
    CYAN,
    GREEN,
    ORANGE,
    RED,
    ROVER_BOX_OFFSET_M,
    ROVER_HALF_SIZES_M,
    T_SIM,
    WHITE,
    YELLOW,
)

if TYPE_CHECKING:
    from planner.mission import Plan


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
