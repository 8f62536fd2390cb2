"""The plan drawn over the orbital image (a PNG for people, not for machines)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from planner.core.atomic import atomic_path
from planner.core.raster import to_uint8

# BGR
HAZARD = (40, 40, 230)
WALL = (0, 120, 255)  # steep ground found on the terrain (a hazard the image missed or not)
REJECTED = (60, 90, 200)
VIABLE = (80, 200, 80)
RIM = (255, 140, 30)
PATH = (0, 230, 255)
LZ = (255, 255, 0)
PIT = (200, 60, 200)
VIEW = (255, 255, 120)  # pit surface in sight of the goal's camera
WORST = (255, 0, 255)
TEXT = (255, 255, 255)


def slope_colour(slope_deg: np.ndarray, limit_deg: float) -> np.ndarray:
    """BGR uint8 per slope: green on flat ground, yellow at half the limit, red at it."""
    f = np.clip(np.asarray(slope_deg, float) / max(limit_deg, 1e-9), 0.0, 1.0)
    g = np.where(f < 0.5, 220, 220 * (1.0 - f) / 0.5)
    r = np.where(f < 0.5, 440 * f, 255)
    return np.stack([np.full_like(f, 40), g, r], axis=-1).astype(np.uint8)


def _route_by_slope(bgr: np.ndarray, plan, width: int) -> None:
    """The route coloured by the slope under it, the worst point ringed."""
    rt = plan.route_terrain
    p = np.asarray(plan.best.polyline_rc, float)
    seg = np.hypot(*np.diff(p, axis=0).T) * plan.frame.mpp
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    rr = np.interp(rt.arc_m, cum, p[:, 0])
    cc = np.interp(rt.arc_m, cum, p[:, 1])
    pts = np.rint(np.stack([cc, rr], axis=1)).astype(int)
    colours = slope_colour(rt.slope_deg, plan.terrain.slope_limit_deg)
    for i in range(len(pts) - 1):  # about two samples a metre: a thousand short lines
        cv2.line(bgr, tuple(pts[i]), tuple(pts[i + 1]), tuple(int(v) for v in colours[i]),
                 width, cv2.LINE_AA)
    k = int(np.argmax(rt.slope_deg))
    cv2.circle(bgr, tuple(pts[k]), 3 * width + 2, WORST, max(1, width // 2 + 1), cv2.LINE_AA)


def _caption(bgr: np.ndarray, plan) -> None:
    rt, view = plan.route_terrain, plan.goal_view
    lines = []
    if rt is not None:
        lines.append(f"worst slope {rt.worst_slope_deg:.1f} deg at {rt.worst_at_m:.0f} m "
                     f"(plan limit {plan.terrain.slope_limit_deg:g}, rated "
                     f"{plan.terrain.rated_slope_deg:g}); {plan.terrain.terrain.kind}")
    if view is not None:
        lines.append(f"goal vantage sees {view:.2f} of the pit (min "
                     f"{plan.objective.min_view:g})")
    scale = max(bgr.shape[:2]) / 1600.0
    for i, text in enumerate(lines):
        org = (int(10 * scale), int((30 + 30 * i) * scale))
        cv2.putText(bgr, text, org, cv2.FONT_HERSHEY_SIMPLEX, 0.8 * scale, (0, 0, 0),
                    max(1, int(4 * scale)), cv2.LINE_AA)
        cv2.putText(bgr, text, org, cv2.FONT_HERSHEY_SIMPLEX, 0.8 * scale, TEXT,
                    max(1, int(1.5 * scale)), cv2.LINE_AA)


def draw_plan(image: np.ndarray, plan, max_side_px: int = 2560) -> np.ndarray:
    """BGR uint8 picture: hazards (red tint; steep ground found on the terrain orange), LZ
    candidates (viable green, rejected dark red), pit outline (magenta), what the goal's camera
    sees of the pit (pale cyan), rim goals (blue), the route (yellow; with terrain coloured by
    the slope under it, green to red at the plan's limit, the worst point ringed), LZ disc
    (cyan), and a caption with the worst slope and the goal's view."""
    g = to_uint8(np.asarray(image))
    bgr = cv2.cvtColor(g, cv2.COLOR_GRAY2BGR)
    occ = plan.hazards.occupancy
    tint = bgr.copy()
    tint[occ] = HAZARD
    if plan.terrain is not None:
        tint[plan.terrain.wall & ~occ] = WALL
    v = plan.goals.vantages if plan.goals is not None else None
    if v is not None:
        from planner.vantage import viewshed

        seen = viewshed(plan.terrain.terrain.elevation_m, plan.goal_rc, v.mast_height_m,
                        plan.goals.edge)
        tint[seen] = VIEW
    bgr = cv2.addWeighted(bgr, 0.55, tint, 0.45, 0)
    mpp = plan.frame.mpp
    dot = max(1, round(2.0 / mpp))
    for (x, y), ok in zip(plan.candidates.px, plan.candidates.viable, strict=True):
        cv2.circle(bgr, (round(x), round(y)), dot, VIABLE if ok else REJECTED, -1)
    outline = np.asarray(plan.pit.outline_px, np.int32).reshape(-1, 1, 2)
    cv2.polylines(bgr, [outline], True, PIT, max(1, round(2 / mpp)))
    for r, c in plan.rim_goals_rc[:: max(1, len(plan.rim_goals_rc) // 400)]:
        bgr[r, c] = RIM
    b = plan.best
    width = max(1, round(3 / mpp))
    if plan.route_terrain is not None:
        _route_by_slope(bgr, plan, width)
    else:
        poly = np.rint(b.polyline_rc[:, ::-1]).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(bgr, [poly], False, PATH, width, cv2.LINE_AA)
    lz = (int(b.start_rc[1]), int(b.start_rc[0]))
    cv2.circle(bgr, lz, round(plan.config.lander.diameter_m / 2 / mpp), LZ, max(1, round(3 / mpp)))
    gx, gy = int(b.goal_rc[1]), int(b.goal_rc[0])
    s = max(4, round(8 / mpp))
    diamond = np.array([[gx, gy - s], [gx + s, gy], [gx, gy + s], [gx - s, gy]], np.int32)
    cv2.fillPoly(bgr, [diamond], RIM)
    _caption(bgr, plan)
    scale = min(1.0, max_side_px / max(bgr.shape[:2]))
    if scale < 1.0:
        bgr = cv2.resize(bgr, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    return bgr


def write_png(path: str | Path, bgr: np.ndarray) -> Path:
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), bgr):
            raise OSError(f"could not write {path}")
    return Path(path)
