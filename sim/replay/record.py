"""The replay's layout (``blueprint``) and its facade (``record_mission``: every stage into
one ``.rrd``, atomically, headless)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from planner.core.atomic import atomic_path
from planner.core.errors import InputError
from sim.replay.data import ReplayOptions, sim_log_from
from sim.replay.drive import log_simulation
from sim.replay.optimization import log_optimization
from sim.replay.orbit import log_orbit_map
from sim.replay.style import APP_ID, T_ITER, T_SIM
from sim.replay.views import ViewDefaults, view_defaults

if TYPE_CHECKING:
    from planner.mission import Plan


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
