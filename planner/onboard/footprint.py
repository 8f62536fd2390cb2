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

CLEAR, UNKNOWN, OBSTACLE, TOO_STEEP, OFF_MAP, TILT = 0, 1, 2, 3, 4, 5
STATUS = ("clear", "unknown", "obstacle", "too_steep", "off_map", "tilt")
# Where a wheel rests: the highest point under it, sampled along the body x axis at these
# fractions of the wheel radius (the tyre meets a bump ahead or behind its axle).
WHEEL_SAMPLES = (-0.67, 0.0, 0.67)
CHECK_OBSTACLE, CHECK_UNKNOWN = 1, 2  # what a sample point is checked for (bits)


@dataclass(frozen=True)
class Footprint:
    """Half length (along the body x axis) and half width of the rover over its wheels (m),
    and the margin added on every side."""

    half_length_m: float
    half_width_m: float
    margin_m: float = 0.15
    # The wheel centres at (+-x, +-y) in the body frame and the wheel radius (m); None: the
    # rectangle's corners (models/rover.xml: 0.35, 0.42 and 0.15).
    wheel_xy_m: tuple[float, float] | None = None
    wheel_radius_m: float = 0.15

    def __post_init__(self) -> None:
        if not (self.half_length_m > 0 and self.half_width_m > 0 and self.margin_m >= 0
                and self.wheel_radius_m > 0):
            raise InputError(f"footprint: expected positive half sizes and margin >= 0, got "
                             f"{self}")
        if self.wheel_xy_m is not None and not (
                0 < self.wheel_xy_m[0] <= self.half_length_m
                and 0 < self.wheel_xy_m[1] <= self.half_width_m):
            raise InputError(f"footprint: expected wheel centres inside the rectangle, got "
                             f"{self.wheel_xy_m}")

    def wheel_samples(self) -> np.ndarray:
        """Body-frame points ``(4, S, 2)`` where each wheel (front left, front right, rear
        left, rear right) may rest (``WHEEL_SAMPLES``)."""
        wx, wy = self.wheel_xy_m or (self.half_length_m, self.half_width_m)
        out = np.zeros((4, len(WHEEL_SAMPLES), 2))
        for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
            for j, f in enumerate(WHEEL_SAMPLES):
                out[i, j] = (sx * wx + f * self.wheel_radius_m, sy * wy)
        return out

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


@numba.njit(cache=True, inline="always")
def _plane_tilt(ax: float, ay: float, az: float, bx: float, by: float, bz: float, qx: float,
                qy: float, qz: float) -> float:
    """Tilt (rad) of the plane through three points."""
    ux, uy, uz = bx - ax, by - ay, bz - az
    vx, vy, vz = qx - ax, qy - ay, qz - az
    nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    return math.atan2(math.hypot(nx, ny), abs(nz))


@numba.njit(cache=True)
def wheel_tilt(x: float, y: float, yaw: float, wheels: np.ndarray, ground: np.ndarray,
               cx: float, cy: float, cell: float) -> float:
    """The body tilt (rad) the rover would stand at in this pose, predicted from the map
    (after GESTALT: the chassis over its wheel contacts, rocks included): each wheel rests on
    the highest of its sample points (``wheels``: ``Footprint.wheel_samples``), each point's
    height its cell's mid height carried to the point along the cell's ground gradient, or
    the cell's highest point less what the gradient spreads over a cell, the larger
    (``ground``: ``ground_heights``): a tilted plane reads true whatever the lattice, and a
    bump or a rock top stands at its height; a rigid
    four-wheeled chassis rests on the diagonal pair standing higher and may rock onto either
    other wheel: the worse of those two planes. 0 when a wheel has no sensed cell under it
    (not judged: the unknown check is the footprint's)."""
    n = ground.shape[0]
    half = (n - 1) / 2.0
    c, s = math.cos(yaw), math.sin(yaw)
    px = np.empty(4)
    py = np.empty(4)
    pz = np.empty(4)
    for i in range(4):
        z = -np.inf
        for j in range(wheels.shape[1]):
            bx, by = wheels[i, j, 0], wheels[i, j, 1]
            qx = x + c * bx - s * by
            qy = y + s * bx + c * by
            col = int(np.rint((qx - cx) / cell + half))
            row = int(np.rint(half - (qy - cy) / cell))
            if not (0 <= row < n and 0 <= col < n) or not np.isfinite(ground[row, col, 0]):
                continue
            zq = max(ground[row, col, 0]
                     + ground[row, col, 1] * (qx - (cx + (col - half) * cell))
                     + ground[row, col, 2] * (qy - (cy + (half - row) * cell)),
                     ground[row, col, 3])
            if zq > z:
                z = zq
        if not np.isfinite(z):
            return 0.0
        bx, by = wheels[i, wheels.shape[1] // 2, 0], wheels[i, wheels.shape[1] // 2, 1]
        px[i], py[i], pz[i] = c * bx - s * by, s * bx + c * by, z
    # Wheels 0 FL, 1 FR, 2 RL, 3 RR: diagonals (0, 3) and (1, 2).
    if pz[0] + pz[3] >= pz[1] + pz[2]:
        a, b, o1, o2 = 0, 3, 1, 2
    else:
        a, b, o1, o2 = 1, 2, 0, 3
    t1 = _plane_tilt(px[a], py[a], pz[a], px[b], py[b], pz[b], px[o1], py[o1], pz[o1])
    t2 = _plane_tilt(px[a], py[a], pz[a], px[b], py[b], pz[b], px[o2], py[o2], pz[o2])
    return max(t1, t2)


@numba.njit(cache=True)
def pose_status(x: float, y: float, yaw: float, samples: np.ndarray, known: np.ndarray,
                obstacle: np.ndarray, too_steep: np.ndarray, cx: float, cy: float,
                cell: float, wheels: np.ndarray, ground: np.ndarray, tilt_max: float) -> int:
    """Status of the footprint (its ``samples``, ``Footprint.check_samples``) at one pose on a
    local map of ``cell`` m cells whose window is centred at ``(cx, cy)``: the worst of its
    cells (obstacle over too steep over unknown), then the body tilt predicted over the wheel
    contacts (``wheel_tilt``) over ``tilt_max`` (rad; inf: not checked). ``obstacle`` is the
    map's obstacles less the cells the rover stands on."""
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
    if worst == CLEAR and tilt_max < np.inf and wheel_tilt(x, y, yaw, wheels, ground, cx,
                                                           cy, cell) > tilt_max:
        return TILT
    return worst


@numba.njit(cache=True)
def sweep_arcs(x: float, y: float, yaw: float, kappas: np.ndarray, length_m: float,
               ds_m: float, samples: np.ndarray, known: np.ndarray, obstacle: np.ndarray,
               too_steep: np.ndarray, slope: np.ndarray, rough: np.ndarray, cx: float,
               cy: float, cell: float, clear_m: np.ndarray, status: np.ndarray,
               cost: np.ndarray, wheels: np.ndarray, ground: np.ndarray,
               tilt_max: float) -> None:
    """For each curvature: how far (m, up to ``length_m``; negative length: backwards) the
    footprint stays clear in steps of ``ds_m`` (``clear_m``), why it stops (``status``,
    CLEAR if it never does) and the mean over the clear part of the ground's slope under the
    centre or the tilt predicted over the wheels, the larger (rad), plus the roughness (m)
    (``cost``)."""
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
            st = pose_status(px, py, pyaw, samples, known, obstacle, too_steep, cx, cy, cell,
                             wheels, ground, tilt_max)
            if st != CLEAR:
                clear_m[a] = (i - 1) * ds_m
                status[a] = st
                break
            col = int(np.rint((px - cx) / cell + half))
            row = int(np.rint(half - (py - cy) / cell))
            sl = slope[row, col]
            rg = rough[row, col]
            tl = wheel_tilt(px, py, pyaw, wheels, ground, cx, cy, cell)
            if np.isfinite(sl):
                acc += max(sl, tl)
                cnt += 1
            if np.isfinite(rg):
                acc += rg
        cost[a] = acc / cnt if cnt else 0.0


@numba.njit(cache=True)
def sweep_turn(x: float, y: float, yaw: float, dyaw: float, step_rad: float,
               samples: np.ndarray, known: np.ndarray, obstacle: np.ndarray,
               too_steep: np.ndarray, cx: float, cy: float, cell: float, wheels: np.ndarray,
               ground: np.ndarray, tilt_max: float) -> tuple[float, int]:
    """A turn in place by ``dyaw`` (rad, signed), checked every ``step_rad``: how far (rad,
    unsigned) it stays clear and the status where it stops (CLEAR if it never does)."""
    steps = max(math.ceil(abs(dyaw) / step_rad), 1)
    for i in range(1, steps + 1):
        a = yaw + dyaw * min(i / steps, 1.0)
        st = pose_status(x, y, a, samples, known, obstacle, too_steep, cx, cy, cell, wheels,
                         ground, tilt_max)
        if st != CLEAR:
            return abs(dyaw) * (i - 1) / steps, st
    return abs(dyaw), CLEAR


@numba.njit(cache=True)
def first_blocked(poses: np.ndarray, samples: np.ndarray, known: np.ndarray,
                  obstacle: np.ndarray, too_steep: np.ndarray, cx: float, cy: float,
                  cell: float, wheels: np.ndarray, ground: np.ndarray,
                  tilt_max: float) -> tuple[int, int]:
    """The first of the poses ``(P, 3)`` (x, y, yaw) whose footprint is not clear, and its
    status; ``(-1, CLEAR)`` when all are."""
    for i in range(poses.shape[0]):
        st = pose_status(poses[i, 0], poses[i, 1], poses[i, 2], samples, known, obstacle,
                         too_steep, cx, cy, cell, wheels, ground, tilt_max)
        if st != CLEAR:
            return i, st
    return -1, CLEAR


@numba.njit(cache=True)
def arc_max_tilt(x: float, y: float, yaw: float, kappa: float, length_m: float, ds_m: float,
                 wheels: np.ndarray, ground: np.ndarray, cx: float, cy: float,
                 cell: float) -> float:
    """The largest tilt (rad) predicted over the wheels (``wheel_tilt``) along an arc of
    ``length_m`` (negative: backwards) from the pose, every ``ds_m``."""
    steps = max(math.ceil(abs(length_m) / ds_m), 1)
    sgn = 1.0 if length_m >= 0 else -1.0
    worst = 0.0
    for i in range(0, steps + 1):
        s = sgn * min(i * ds_m, abs(length_m))
        px, py, pyaw = arc_pose(x, y, yaw, kappa, s)
        worst = max(worst, wheel_tilt(px, py, pyaw, wheels, ground, cx, cy, cell))
    return worst


def ground_heights(z_lo: np.ndarray, z_hi: np.ndarray, sensed: np.ndarray,
                   plane: np.ndarray, cell_m: float,
                   out: np.ndarray | None = None) -> np.ndarray:
    """What ``wheel_tilt`` reads, ``(n, n, 4)`` per cell: the mid height of its points (-inf
    where none were sensed), the gradient of its ground plane (0 where it has none), and its
    highest point less the rise of that gradient across the cell (on a plane, no more than
    any point of it: only what stands above the plane counts)."""
    n = z_lo.shape[0]
    out = np.empty((n, n, 4)) if out is None else out
    g = np.nan_to_num(plane[..., 1:], nan=0.0)
    out[..., 0] = -np.inf
    out[..., 3] = -np.inf
    out[..., 1:3] = g
    lo, hi = z_lo[sensed], z_hi[sensed]
    out[sensed, 0] = 0.5 * (lo + hi)
    out[sensed, 3] = hi - cell_m * np.abs(g[sensed]).sum(axis=-1)
    return out
