"""Waypoint follower: pure pursuit on a polyline, for a skid-steer rover that can turn in place.

Each control step the follower projects the rover onto the polyline (searching forward from the
last projection, so a route that doubles back is not short-cut), takes the target point one
lookahead distance further along it, and steers on the pure-pursuit arc to that point
(curvature ``2 sin(alpha) / L``; Coulter 1992). Three refinements for a rover among rocks:

- Sharp corners are captured: the target never runs past a vertex that turns by more than
  ``corner_deg`` until the rover is within ``corner_capture_m`` of it. Pure pursuit otherwise cuts
  each corner by up to the lookahead, which is where the obstacles the route bends around are.
- Turn in place when the heading error exceeds ``turn_in_place_deg`` (skid steer can), and keep
  turning until it is below ``resume_deg`` (hysteresis, so it does not chatter at the threshold).
- Speed: ``v_max`` scaled down on tight arcs, near the goal (a linear ramp over
  ``goal_slow_m``), and by the caller's ``speed_scale`` (e.g. near detected obstacles).

Units: m, s, rad. Poses in the site frame (x east, y north, yaw CCW from east).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from planner.core.errors import InputError


@dataclass(frozen=True)
class FollowerConfig:
    """Tuning of the follower. Speeds m/s, rates rad/s, distances m, angles deg."""

    lookahead_m: float = 2.0
    v_max_m_s: float = 0.5
    v_min_m_s: float = 0.08  # creep speed at the goal and on the tightest arcs
    omega_max_rad_s: float = 0.6
    turn_in_place_deg: float = 40.0
    resume_deg: float = 12.0
    turn_gain: float = 1.5  # in-place yaw rate per rad of heading error
    curvature_slow: float = 1.5  # v = v_max / (1 + curvature_slow * |kappa| [1/m])
    goal_slow_m: float = 3.0
    corner_deg: float = 35.0
    corner_capture_m: float = 0.4
    search_window_m: float = 6.0  # how far ahead of the last projection to look for the rover

    def __post_init__(self) -> None:
        if not (self.lookahead_m > 0 and self.v_max_m_s > 0 and 0 <= self.v_min_m_s
                <= self.v_max_m_s and self.omega_max_rad_s > 0
                and 0 < self.resume_deg <= self.turn_in_place_deg <= 180):
            raise InputError(f"follower: expected positive lookahead/speeds and "
                             f"0 < resume_deg <= turn_in_place_deg <= 180, got {self}")


@dataclass(frozen=True)
class Command:
    """One control output: forward speed (m/s), yaw rate (rad/s, CCW), the pursued target
    (site m), cross-track error (m), arc length left along the polyline (m), and whether the
    rover is turning in place."""

    v_m_s: float
    omega_rad_s: float
    target_xy: tuple[float, float]
    cross_track_m: float
    remaining_m: float
    turning_in_place: bool


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class PurePursuit:
    """Pure pursuit on a site-frame polyline ``(K, 2)`` (m). ``set_path`` replaces the route
    (after a replan); ``command(x, y, yaw)`` gives the next ``Command``."""

    def __init__(self, polyline_xy_m: np.ndarray, config: FollowerConfig | None = None) -> None:
        self.config = config or FollowerConfig()
        self._turning = False
        self.set_path(polyline_xy_m)

    def set_path(self, polyline_xy_m: np.ndarray, x_m: float | None = None,
                 y_m: float | None = None) -> None:
        """Follow a new polyline. The first projection searches the whole route (or from the
        start when no position is given)."""
        p = np.asarray(polyline_xy_m, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or len(p) < 1 or not np.all(np.isfinite(p)):
            raise InputError(f"polyline: expected a finite (K, 2) array of site metres, got "
                             f"shape {p.shape}")
        if len(p) == 1:
            p = np.vstack([p, p])
        # Drop zero-length segments: they have no direction.
        keep = np.r_[True, np.hypot(*np.diff(p, axis=0).T) > 1e-9]
        p = p[keep] if keep.sum() >= 2 else p[[0, -1]]
        self.path = p
        seg = np.diff(p, axis=0)
        self._seg = seg
        self._seg_len = np.hypot(seg[:, 0], seg[:, 1])
        self._s = np.r_[0.0, np.cumsum(self._seg_len)]
        self._s_list = self._s.tolist()
        self._seg_list = seg.tolist()
        self._len_list = self._seg_len.tolist()
        self._path_list = p.tolist()
        heading = np.arctan2(seg[:, 1], seg[:, 0])
        turn = np.abs((np.diff(heading) + np.pi) % (2 * np.pi) - np.pi)
        # Arc positions of the sharp interior vertices (corners to capture).
        self._corners = self._s[1:-1][turn > math.radians(self.config.corner_deg)]
        self._corner_list = self._corners.tolist()  # sorted (arc order), for bisect
        self._s_proj = 0.0
        self._corner_done = -1.0
        if x_m is not None and y_m is not None:
            self._s_proj = self._project(x_m, y_m, 0.0, self.length_m)[0]

    @property
    def length_m(self) -> float:
        return self._s_list[-1]

    @property
    def progress_m(self) -> float:
        """Arc length of the rover's last projection onto the polyline (m)."""
        return self._s_proj

    def point_at(self, s_m: float) -> np.ndarray:
        """Site point at arc length ``s_m`` along the polyline (clamped to its ends)."""
        return np.array(self._point(s_m))

    def _point(self, s_m: float) -> tuple[float, float]:
        """``point_at`` as a float pair (the hot path: no array per call)."""
        s = min(max(s_m, 0.0), self._s_list[-1])
        i = min(max(bisect.bisect_right(self._s_list, s) - 1, 0), len(self._seg_list) - 1)
        (ax, ay), (dx, dy), ln = self._path_list[i], self._seg_list[i], self._len_list[i]
        f = (s - self._s_list[i]) / ln if ln > 0 else 0.0
        return ax + f * dx, ay + f * dy

    def _project(self, x: float, y: float, s_lo: float, s_hi: float) -> tuple[float, float]:
        """(arc length, distance) of the nearest polyline point to (x, y) among segments that
        overlap arc range [s_lo, s_hi]."""
        # Plain Python over the few segments in the window (usually 1-3): numpy's per-call
        # overhead on such tiny slices cost ~30 us a control step, this ~2 us.
        s_list, seg, path, lens = self._s_list, self._seg_list, self._path_list, self._len_list
        i0 = min(max(bisect.bisect_right(s_list, s_lo) - 1, 0), len(seg) - 1)
        i1 = min(bisect.bisect_right(s_list, s_hi), len(seg))
        best_s, best_d2 = s_lo, math.inf
        for i in range(i0, max(i1, i0 + 1)):
            ax, ay = path[i]
            dx, dy = seg[i]
            ln = lens[i]
            t = ((x - ax) * dx + (y - ay) * dy) / max(ln * ln, 1e-18)
            t = min(max(t, 0.0), 1.0)
            px, py = ax + t * dx - x, ay + t * dy - y
            d2 = px * px + py * py
            if d2 < best_d2:
                # Segments wholly behind s_lo are clamped so progress never runs backwards.
                best_d2, best_s = d2, max(s_list[i] + t * ln, s_lo)
        return best_s, math.sqrt(best_d2)

    def cost_to_go(self, xy_m: np.ndarray, horizon_m: float = 10.0,
                   step_m: float = 0.25) -> np.ndarray:
        """The route's cost-to-go (m) from each site point ``(A, 2)``: the straight line to
        rejoin the route within ``horizon_m`` ahead of the last projection, plus what is left
        of the route from there (the local planner's score of where an arc ends)."""
        s0 = self._s_proj
        s = np.minimum(np.arange(s0, min(s0 + horizon_m, self.length_m) + step_m, step_m),
                       self.length_m)
        pts = self._points_at(s)
        p = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
        d = np.hypot(p[:, None, 0] - pts[None, :, 0], p[:, None, 1] - pts[None, :, 1])
        return (d + (self.length_m - s)[None, :]).min(axis=1)

    def poses_ahead(self, length_m: float, step_m: float) -> np.ndarray:
        """Poses ``(P, 3)`` (x, y, heading of the segment) along the route every ``step_m``
        from the last projection for ``length_m``: where the route would put the rover."""
        s0 = self._s_proj
        s = np.arange(s0 + step_m, min(s0 + length_m, self.length_m) + 1e-9, step_m)
        i = self._segment_of(s)
        return np.column_stack([self._points_at(s), np.arctan2(self._seg[i, 1],
                                                               self._seg[i, 0])])

    def corners_ahead(self, length_m: float) -> np.ndarray:
        """The sharp vertices (turning by more than ``corner_deg``, where the rover turns in
        place) within ``length_m`` ahead of the last projection, ``(k, 4)``: x, y, heading of
        the leg in, heading of the leg out."""
        s0 = self._s_proj
        inner = self._s[1:-1]
        k = np.flatnonzero((inner > s0) & (inner <= s0 + length_m))
        if not len(k):
            return np.zeros((0, 4))
        h = np.arctan2(self._seg[:, 1], self._seg[:, 0])
        turn = np.abs((h[k + 1] - h[k] + np.pi) % (2 * np.pi) - np.pi)
        k = k[turn > math.radians(self.config.corner_deg)]
        return np.column_stack([self.path[k + 1], h[k], h[k + 1]])

    def _segment_of(self, s: np.ndarray) -> np.ndarray:
        return np.clip(np.searchsorted(self._s, s, side="right") - 1, 0, len(self._seg) - 1)

    def _points_at(self, s: np.ndarray) -> np.ndarray:
        """``point_at`` for an array of arc lengths (clamped to the route), ``(n, 2)``."""
        s = np.clip(s, 0.0, self.length_m)
        i = self._segment_of(s)
        f = (s - self._s[i]) / np.maximum(self._seg_len[i], 1e-12)
        return self.path[i] + f[:, None] * self._seg[i]

    def command(self, x_m: float, y_m: float, yaw_rad: float,
                speed_scale: float = 1.0) -> Command:
        """Steer from pose (x, y, yaw); ``speed_scale`` in (0, 1] caps the speed further."""
        cfg = self.config
        s, cross = self._project(x_m, y_m, self._s_proj, self._s_proj + cfg.search_window_m)
        self._s_proj = s
        remaining = self.length_m - s
        s_target = s + cfg.lookahead_m
        # Corner capture: aim at the first sharp vertex ahead until close to it. A vertex once
        # reached stays done: otherwise a rover turning in place at the capture radius (skid
        # steer shifts it a few cm) would flip between the vertex and the next leg.
        corners = self._corner_list
        k = bisect.bisect_right(corners, max(s - 1e-9, self._corner_done))
        for c in corners[k:k + 2]:
            vx, vy = self._point(c)
            if math.hypot(vx - x_m, vy - y_m) <= cfg.corner_capture_m:
                self._corner_done = c  # reached it: pursue past it
                continue
            s_target = min(s_target, c)
            break
        tx, ty = self._point(s_target)
        dist_t = math.hypot(tx - x_m, ty - y_m)
        end_x, end_y = self._path_list[-1]
        to_end = math.hypot(end_x - x_m, end_y - y_m)
        if dist_t < 1e-6:
            return Command(0.0, 0.0, (tx, ty), cross, remaining, False)
        alpha = _wrap(math.atan2(ty - y_m, tx - x_m) - yaw_rad)
        limit = math.radians(cfg.resume_deg if self._turning else cfg.turn_in_place_deg)
        self._turning = abs(alpha) > limit
        if self._turning:
            omega = max(-cfg.omega_max_rad_s, min(cfg.omega_max_rad_s, cfg.turn_gain * alpha))
            return Command(0.0, omega, (tx, ty), cross, remaining, True)
        # Pure pursuit arc through the target; the chord is the distance to the target.
        kappa = 2.0 * math.sin(alpha) / max(dist_t, 1e-6)
        v = cfg.v_max_m_s / (1.0 + cfg.curvature_slow * abs(kappa))
        v *= min(1.0, max(speed_scale, 0.0))
        v = min(v, cfg.v_max_m_s * max(to_end, 0.0) / cfg.goal_slow_m)
        v = max(v, cfg.v_min_m_s)
        omega = v * kappa
        if abs(omega) > cfg.omega_max_rad_s:
            # Keep the arc, slow down to honour the yaw-rate limit.
            v *= cfg.omega_max_rad_s / abs(omega)
            omega = math.copysign(cfg.omega_max_rad_s, omega)
        return Command(v, omega, (tx, ty), cross, remaining, False)
