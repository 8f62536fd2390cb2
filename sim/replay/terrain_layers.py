"""The terrain layers of a plan as arrays for the replay (``sim.replay.orbit.log_terrain`` logs
them; no rerun here): the slope layer's classes, the goal camera's viewshed over the pit, the
vantages' colours by view, the route cut into short strips coloured by the slope under it."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sim.replay.data import rc_xy
from sim.replay.style import CLS_SLOPE_HIGH, CLS_SLOPE_MID, CLS_SLOPE_OVER, CLS_VIEW, CLS_WALL

if TYPE_CHECKING:
    from planner.mission import Plan

SLOPE_GENTLE_DEG = 5.0


def slope_classes(slope_deg: np.ndarray, limit_deg: float, wall: np.ndarray) -> np.ndarray:
    """uint8 classes of the slope layer: 0 below ``SLOPE_GENTLE_DEG``, then up to half the
    plan's limit, up to the limit, over it, and walls."""
    s = np.asarray(slope_deg)
    out = np.zeros(s.shape, dtype=np.uint8)
    out[s >= SLOPE_GENTLE_DEG] = CLS_SLOPE_MID
    out[s >= 0.5 * limit_deg] = CLS_SLOPE_HIGH
    out[s > limit_deg] = CLS_SLOPE_OVER
    out[np.asarray(wall, dtype=bool)] = CLS_WALL
    return out


def goal_viewshed(plan: Plan) -> np.ndarray | None:
    """uint8 ``CLS_VIEW`` where the goal's camera sees the pit (None: no vantages scored)."""
    v = plan.goals.vantages if plan.goals is not None else None
    if v is None or plan.terrain is None:
        return None
    from planner.vantage import viewshed

    seen = viewshed(plan.terrain.terrain.elevation_m, plan.goal_rc, v.mast_height_m,
                    plan.goals.edge)
    return seen.astype(np.uint8) * np.uint8(CLS_VIEW)


def vantage_colours(view: np.ndarray, ok: np.ndarray, good: tuple[int, int, int],
                    poor: tuple[int, int, int]) -> np.ndarray:
    """RGB uint8 per vantage: ``good`` scaled by its view (brightest the best), ``poor``
    dimmed where below the minimum."""
    shade = np.clip(view / max(float(view.max()), 1e-9), 0.0, 1.0) if len(view) else view
    return np.where(ok[:, None], np.array(good) * (0.4 + 0.6 * shade[:, None]),
                    np.array(poor) * 0.6).astype(np.uint8)


def route_slope_strips(plan: Plan) -> tuple[list[np.ndarray], np.ndarray, np.ndarray] | None:
    """``(strips, rgb, worst_xy)``: the route between consecutive slope samples in rerun
    image coordinates, each strip's colour (green to red at the plan's limit) and the worst
    point; None without terrain."""
    rt = plan.route_terrain
    if rt is None or len(rt.arc_m) < 2:
        return None
    from planner.overlay import slope_colour

    p = np.asarray(plan.best.polyline_rc, float)
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))]) * plan.frame.mpp
    pts = rc_xy(np.stack([np.interp(rt.arc_m, cum, p[:, 0]),
                          np.interp(rt.arc_m, cum, p[:, 1])], axis=1))
    rgb = slope_colour(rt.slope_deg, plan.terrain.slope_limit_deg)[:-1, ::-1]
    k = int(np.argmax(rt.slope_deg))
    return [pts[i:i + 2] for i in range(len(pts) - 1)], rgb, pts[k:k + 1]
