"""The rover's footprint checked against the local map (``planner.onboard.local_map``), pose
by pose: the rectangle of the chassis and wheels plus a margin, at the pose's heading, not a
disc. A pose is clear when every cell under the rectangle is known and no obstacle, and the
ground under its centre is not too steep; the first of these that fails is its status.

Two outlines are checked: the rectangle plus the margin must hold no obstacle, the rectangle
itself (the chassis and wheels) no unknown cell either: a cell in the margin ring may be
unseen (beside the rover at the landing site, say), one under the rover may not.

Motions are sampled as poses: an arc of curvature ``kappa`` (1/m, CCW positive) driven
``s`` metres forward (or back, ``s < 0``) from ``(x, y, yaw)``, or a turn in place, in steps
that move no point of the rectangle by more than half a cell. So a cell cannot get inside
the footprint without crossing its outline, and the outlines alone are sampled (points at
most half a cell apart, ``Footprint.check_samples``): every cell they cross is read. Cells the
rover stands on (``traversed``, under the chassis) are never obstacles to it: whatever is
there it is already over.

Units: m, rad; site frame (x east, y north, yaw CCW from east).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from planner.core.errors import InputError

CLEAR, UNKNOWN, OBSTACLE, TOO_STEEP, OFF_MAP = 0, 1, 2, 3, 4
STATUS = ("clear", "unknown", "obstacle", "too_steep", "off_map")
CHECK_OBSTACLE, CHECK_UNKNOWN = 1, 2  # what a sample point is checked for (bits)


@dataclass(frozen=True)
class Footprint:
    """Half length (along the body x axis) and half width of the rover over its wheels (m),
    and the margin added on every side."""

    half_length_m: float
    half_width_m: float
    margin_m: float = 0.15

    def __post_init__(self) -> None:
        if not (self.half_length_m > 0 and self.half_width_m > 0 and self.margin_m >= 0):
            raise InputError(f"footprint: expected positive half sizes and margin >= 0, got "
                             f"{self}")

    @property
    def circumradius_m(self) -> float:
        """What a turn in place sweeps: the corner of the rectangle with its margin."""
        return math.hypot(self.half_length_m + self.margin_m, self.half_width_m + self.margin_m)

    def samples(self, spacing_m: float) -> np.ndarray:
        """Body-frame points ``(K, 2)`` covering the rectangle plus margin, at most
        ``spacing_m`` apart along each axis, its edges included."""
        gx, gy = np.meshgrid(*self._axes(spacing_m), indexing="ij")
        return np.ascontiguousarray(np.stack([gx.ravel(), gy.ravel()], axis=1))

    def outline(self, spacing_m: float) -> np.ndarray:
        """Body-frame points ``(K, 2)`` on the outline of the rectangle plus margin, at most
        ``spacing_m`` apart."""
        ax, ay = self._axes(spacing_m)
        hl, hw = ax[-1], ay[-1]
        pts = np.concatenate([np.stack([ax, np.full(len(ax), -hw)], 1),
                              np.stack([ax, np.full(len(ax), hw)], 1),
                              np.stack([np.full(len(ay) - 2, -hl), ay[1:-1]], 1),
                              np.stack([np.full(len(ay) - 2, hl), ay[1:-1]], 1)])
        return np.ascontiguousarray(pts)

    def check_samples(self, spacing_m: float) -> np.ndarray:
        """``(K, 3)`` body-frame points ``(x, y, what)`` of the two outlines: ``what`` 1 on the
        rectangle plus margin (checked for obstacles), 3 on the rectangle itself (checked for
        obstacles and unknown cells)."""
        outer = self.outline(spacing_m)
        inner = Footprint(self.half_length_m, self.half_width_m, 0.0).outline(spacing_m)
        return np.ascontiguousarray(np.vstack([
            np.column_stack([outer, np.full(len(outer), float(CHECK_OBSTACLE))]),
            np.column_stack([inner, np.full(len(inner), float(CHECK_OBSTACLE | CHECK_UNKNOWN))])]))

    def _axes(self, spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
        hl, hw = self.half_length_m + self.margin_m, self.half_width_m + self.margin_m
        nx = max(math.ceil(2 * hl / spacing_m), 1) + 1
        ny = max(math.ceil(2 * hw / spacing_m), 1) + 1
        return np.linspace(-hl, hl, nx), np.linspace(-hw, hw, ny)


@numba.njit(cache=True, inline="always")
def arc_pose(x: float, y: float, yaw: float, kappa: float, s: float
             ) -> tuple[float, float, float]:
    """Pose after driving ``s`` m (negative: backwards) on an arc of curvature ``kappa``."""
    if abs(kappa) < 1e-9:
        return x + s * math.cos(yaw), y + s * math.sin(yaw), yaw
    nyaw = yaw + kappa * s
    return (x + (math.sin(nyaw) - math.sin(yaw)) / kappa,
            y - (math.cos(nyaw) - math.cos(yaw)) / kappa, nyaw)


@numba.njit(cache=True)
def pose_status(x: float, y: float, yaw: float, samples: np.ndarray, known: np.ndarray,
                obstacle: np.ndarray, too_steep: np.ndarray, cx: float, cy: float,
                cell: float) -> int:
    """Status of the footprint (its ``samples``, ``Footprint.check_samples``) at one pose on a
    local map of ``cell`` m cells whose window is centred at ``(cx, cy)``: the worst of its
    cells (obstacle over too steep over unknown). ``obstacle`` is the map's obstacles less the
    cells the rover stands on."""
    n = known.shape[0]
    half = (n - 1) / 2.0
    c, s = math.cos(yaw), math.sin(yaw)
    worst = CLEAR
    for k in range(samples.shape[0]):
        bx, by = samples[k, 0], samples[k, 1]
        what = int(samples[k, 2])
        px = x + c * bx - s * by
        py = y + s * bx + c * by
        col = int(np.rint((px - cx) / cell + half))
        row = int(np.rint(half - (py - cy) / cell))
        if row < 0 or row >= n or col < 0 or col >= n:
            return OFF_MAP
        if obstacle[row, col]:
            return OBSTACLE
        if what & CHECK_UNKNOWN and not known[row, col]:
            worst = UNKNOWN
    col = int(np.rint((x - cx) / cell + half))
    row = int(np.rint(half - (y - cy) / cell))
    if 0 <= row < n and 0 <= col < n and too_steep[row, col]:
        return TOO_STEEP
    return worst


@numba.njit(cache=True)
def sweep_arcs(x: float, y: float, yaw: float, kappas: np.ndarray, length_m: float,
               ds_m: float, samples: np.ndarray, known: np.ndarray, obstacle: np.ndarray,
               too_steep: np.ndarray, slope: np.ndarray, rough: np.ndarray, cx: float,
               cy: float, cell: float, clear_m: np.ndarray, status: np.ndarray,
               cost: np.ndarray) -> None:
    """For each curvature: how far (m, up to ``length_m``; negative length: backwards) the
    footprint stays clear in steps of ``ds_m`` (``clear_m``), why it stops (``status``,
    CLEAR if it never does) and the mean slope (rad) plus roughness (m) under the centre
    over the clear part (``cost``)."""
    n = known.shape[0]
    half = (n - 1) / 2.0
    steps = max(math.ceil(abs(length_m) / ds_m), 1)
    sgn = 1.0 if length_m >= 0 else -1.0
    for a in range(kappas.shape[0]):
        clear_m[a] = abs(length_m)
        status[a] = CLEAR
        acc = 0.0
        cnt = 0
        for i in range(1, steps + 1):
            s = sgn * min(i * ds_m, abs(length_m))
            px, py, pyaw = arc_pose(x, y, yaw, kappas[a], s)
            st = pose_status(px, py, pyaw, samples, known, obstacle, too_steep, cx, cy, cell)
            if st != CLEAR:
                clear_m[a] = (i - 1) * ds_m
                status[a] = st
                break
            col = int(np.rint((px - cx) / cell + half))
            row = int(np.rint(half - (py - cy) / cell))
            sl = slope[row, col]
            rg = rough[row, col]
            if np.isfinite(sl):
                acc += sl
                cnt += 1
            if np.isfinite(rg):
                acc += rg
        cost[a] = acc / cnt if cnt else 0.0


@numba.njit(cache=True)
def sweep_turn(x: float, y: float, yaw: float, dyaw: float, step_rad: float,
               samples: np.ndarray, known: np.ndarray, obstacle: np.ndarray,
               too_steep: np.ndarray, cx: float, cy: float, cell: float) -> tuple[float, int]:
    """A turn in place by ``dyaw`` (rad, signed), checked every ``step_rad``: how far (rad,
    unsigned) it stays clear and the status where it stops (CLEAR if it never does)."""
    steps = max(math.ceil(abs(dyaw) / step_rad), 1)
    for i in range(1, steps + 1):
        a = yaw + dyaw * min(i / steps, 1.0)
        st = pose_status(x, y, a, samples, known, obstacle, too_steep, cx, cy, cell)
        if st != CLEAR:
            return abs(dyaw) * (i - 1) / steps, st
    return abs(dyaw), CLEAR


@numba.njit(cache=True)
def first_blocked(poses: np.ndarray, samples: np.ndarray, known: np.ndarray,
                  obstacle: np.ndarray, too_steep: np.ndarray, cx: float, cy: float,
                  cell: float) -> tuple[int, int]:
    """The first of the poses ``(P, 3)`` (x, y, yaw) whose footprint is not clear, and its
    status; ``(-1, CLEAR)`` when all are."""
    for i in range(poses.shape[0]):
        st = pose_status(poses[i, 0], poses[i, 1], poses[i, 2], samples, known, obstacle,
                         too_steep, cx, cy, cell)
        if st != CLEAR:
            return i, st
    return -1, CLEAR
