"""Where the replay's views open (``sim.replay.record.blueprint`` takes them): the orbit map's
box on the plan and the drive, the 3-D eye broadside to the drive, the plots' time ranges. No
rerun here."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from sim.replay.data import SimLog, map_xy, rc_xy

if TYPE_CHECKING:
    from planner.mission import Plan

MAP_MARGIN = 0.25  # the map opens on the plan and the drive plus this fraction of their span
MAP_MIN_SPAN_PX = 64.0
EYE_ELEVATION_DEG = 50.0  # the 3-D eye looks down at the drive from this high ...
# ... and this far away, from the side (the drive fills the width of a landscape view): the
# larger of these multiples of its length and of its width.
EYE_DISTANCE_ALONG, EYE_DISTANCE_ACROSS = 0.65, 2.0
EYE_MIN_DISTANCE_M = 30.0


@dataclass(frozen=True)
class ViewDefaults:
    """Where the views open: the orbit map's visible box (rerun image coordinates, ``x0, x1,
    y0, y1`` pixels) and the 3-D eye (site metres: its position and the point it looks at)."""

    map_bounds_px: tuple[float, float, float, float] | None = None
    eye_position_m: tuple[float, float, float] | None = None
    eye_target_m: tuple[float, float, float] | None = None
    drive_s: tuple[float, float] | None = None  # the plots' time axis: the whole drive
    iterations: tuple[int, int] | None = None  # the SA plots' axis: every iteration


def view_defaults(plan: Plan, sim: SimLog | None = None) -> ViewDefaults:
    """The map box around the LZ disc, route, goal, pit and (with a drive) the track and every
    route; the eye broadside to the drive (the side facing south-east of the two), looking at
    the middle of its box at the drive's median height."""
    frame, b = plan.frame, plan.best
    r_px = plan.config.lander.diameter_m / 2.0 / frame.mpp
    lz = rc_xy(np.array(b.start_rc))
    pts = [rc_xy(b.polyline_rc), lz - r_px, lz + r_px, rc_xy(np.array(b.goal_rc)),
           map_xy(plan.pit.outline_px)]
    drive_m = [np.asarray(plan.waypoints_m, np.float64).reshape(-1, 2)]
    if sim is not None:
        drive_m += [sim.xyz_m[:, :2], *[np.reshape(r, (-1, 2)) for r in sim.routes_xy_m]]
        pts += [map_xy(frame.m_to_px(p)) for p in drive_m[1:] if len(p)]
    allp = np.concatenate([p for p in pts if len(p)]).astype(np.float64)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = MAP_MARGIN * max(float((hi - lo).max()), MAP_MIN_SPAN_PX)
    bounds = (float(lo[0] - pad), float(hi[0] + pad), float(lo[1] - pad), float(hi[1] + pad))
    trace = plan.optimizer.trace or []
    iterations = ((int(trace[0]["iteration"]), int(trace[-1]["iteration"])) if trace
                  else None)
    if sim is None or sim.steps == 0:
        return ViewDefaults(map_bounds_px=bounds, iterations=iterations)

    xy = np.concatenate([p for p in drive_m if len(p)])
    mid = 0.5 * (xy.min(axis=0) + xy.max(axis=0))
    # Principal axis of the drive; the eye sits on its normal.
    _, _, vt = np.linalg.svd(xy - xy.mean(axis=0), full_matrices=False)
    axis = vt[0] if len(vt) else np.array([0.0, 1.0])
    normal = np.array([axis[1], -axis[0]])
    if normal @ np.array([1.0, -1.0]) < 0:
        normal = -normal
    along = xy @ axis
    across = xy @ normal
    z = float(np.median(sim.z_m))  # the drive's own height (the box's middle may be in a pit)
    el = math.radians(EYE_ELEVATION_DEG)
    d = max(EYE_DISTANCE_ALONG * float(np.ptp(along)),
            EYE_DISTANCE_ACROSS * float(np.ptp(across)), EYE_MIN_DISTANCE_M)
    eye = (mid[0] + d * math.cos(el) * normal[0], mid[1] + d * math.cos(el) * normal[1],
           z + d * math.sin(el))
    return ViewDefaults(map_bounds_px=bounds, eye_position_m=tuple(float(v) for v in eye),
                        eye_target_m=(float(mid[0]), float(mid[1]), z),
                        drive_s=(float(sim.time_s[0]), float(sim.time_s[-1])),
                        iterations=iterations)
