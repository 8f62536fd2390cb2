"""The rover's local map: a rolling grid of fine cells around it, filled from every 3-D point
its hazard cameras return, with a goodness per cell (after GESTALT, the MER/MSL navigator:
Goldberg, Maimone & Matthies 2002, "Stereo vision and rover navigation software for planetary
exploration", IEEE Aerospace Conf.).

Per cell (``cell_m``, 0.2 m by default: a fifth of the rover's length):
- ``z_lo`` / ``z_hi``: the lowest and highest point that fell in it (terrain and rock alike:
  the map is not told which is which);
- ``known``: a point fell in it, or the rover stood on it (``mark_traversed``), or it is a
  one-cell hole between sensed, hazard-free cells (the range image is subsampled). Every other
  cell is *unknown*: never free.
Over the rover's footprint (a ``window_m`` square centred on the cell, the rover's size), a
least-squares plane through the known cells' ``z_lo`` (cells already found to be obstacles
left out, so a rock does not tilt the ground under it) gives
- ``slope_deg``: the plane's tilt, what the chassis would stand at there (NaN: too few known
  cells to tell);
- ``rough_m``: the RMS residual about it;
- ``step_m``: how far the cell's points stand above (``z_hi``) or fall below (``z_lo``) that
  plane, the larger. A cell whose step exceeds ``step_max_m`` is an ``obstacle``: a rock, a
  ledge, a hole, whatever sticks out by more than the rover can take under its belly or
  wheels (the chassis clears 0.18 m; the default 0.12 m leaves room for the plane's own
  error). A cell where the rover would stand steeper than ``max_slope_deg`` is ``too_steep``.

The window is a square of cells aligned with the site axes; it moves with the rover by whole
cells (``recentre``), so cells keep their place on a lattice fixed in the site frame. Only
cells near new points are re-evaluated (integral images over the changed box; numba).

Grid: a ``planner.core.frames.GridFrame`` (row 0 north, x east, y north, site metres).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from planner.core.errors import InputError
from planner.core.frames import GridFrame

MIN_FIT_CELLS = 6  # known cells a plane needs (of the 49 of a 7 x 7 window)
FILL_NEIGHBOURS = 6  # known, hazard-free 8-neighbours that fill a one-cell hole


@dataclass(frozen=True)
class LocalMapConfig:
    """Cell size, window side, the goodness limits. Distances m, angles deg."""

    cell_m: float = 0.2
    size_m: float = 12.8
    recentre_m: float = 1.0
    window_m: float = 1.4
    step_max_m: float = 0.12
    max_slope_deg: float = 20.0

    def __post_init__(self) -> None:
        if not (0.05 <= self.cell_m <= 0.5 and self.size_m >= 8 * self.cell_m
                and 0 < self.recentre_m < self.size_m / 4 and self.window_m >= 3 * self.cell_m
                and self.step_max_m > 0 and 0 < self.max_slope_deg < 90):
            raise InputError(f"local map: expected 0.05 <= cell_m <= 0.5, size_m >= 8 cells, "
                             f"0 < recentre_m < size_m / 4, window_m >= 3 cells, step_max_m > 0,"
                             f" 0 < max_slope_deg < 90; got {self}")

    @property
    def cells(self) -> int:
        """Cells a side (even: the centre of the window is a cell corner)."""
        n = math.ceil(self.size_m / self.cell_m)
        return n + (n % 2)

    @property
    def half_window(self) -> int:
        return max(1, round(self.window_m / self.cell_m / 2.0))


@numba.njit(cache=True)
def _insert(pts: np.ndarray, cx: float, cy: float, cell: float, n: int, z_lo: np.ndarray,
            z_hi: np.ndarray, sensed: np.ndarray, box: np.ndarray) -> int:
    """Drop points ``(K, 3)`` into their cells (window centre ``(cx, cy)``); grows ``box``
    ``(r0, r1, c0, c1)`` over the cells touched. Returns the points kept."""
    half = (n - 1) / 2.0
    kept = 0
    for i in range(pts.shape[0]):
        x, y, z = pts[i, 0], pts[i, 1], pts[i, 2]
        if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(z)):
            continue
        c = int(np.rint((x - cx) / cell + half))
        r = int(np.rint(half - (y - cy) / cell))
        if r < 0 or r >= n or c < 0 or c >= n:
            continue
        kept += 1
        if z < z_lo[r, c]:
            z_lo[r, c] = z
        if z > z_hi[r, c]:
            z_hi[r, c] = z
        sensed[r, c] = True
        box[0] = min(box[0], r)
        box[1] = max(box[1], r + 1)
        box[2] = min(box[2], c)
        box[3] = max(box[3], c + 1)
    return kept


@numba.njit(cache=True)
def _plane_fit(z_lo: np.ndarray, use: np.ndarray, k: int, r0: int, r1: int, c0: int, c1: int,
               cell: float, sat: np.ndarray, slope: np.ndarray, rough: np.ndarray,
               plane: np.ndarray) -> None:
    """For each cell of rows r0:r1, cols c0:c1: the least-squares plane through ``z_lo`` of
    the ``use`` cells in its (2k+1)^2 window, from integral images (``sat``, a scratch
    ``(n + 1, n + 1, 10)`` buffer) over the box grown by k. Writes the slope (rad; NaN when
    fewer than MIN_FIT_CELLS), the RMS residual (m) and the plane's height and gradient at
    the cell (``plane[r, c]``: z, dz/dx, dz/dy, per m)."""
    n = z_lo.shape[0]
    a0, a1 = max(r0 - k, 0), min(r1 + k, n)
    b0, b1 = max(c0 - k, 0), min(c1 + k, n)
    h, w = a1 - a0, b1 - b0
    zref = 0.0
    cnt = 0
    for r in range(a0, a1):
        for c in range(b0, b1):
            if use[r, c]:
                zref += z_lo[r, c]
                cnt += 1
    zref = zref / cnt if cnt else 0.0
    # Integral images of 1, x, y, z, xx, xy, yy, xz, yz, zz over the used cells (x = column,
    # y = -row, in cells from the box corner; z from zref, for conditioning).
    for j in range(w + 1):
        for q in range(10):
            sat[0, j, q] = 0.0
    for i in range(1, h + 1):
        for q in range(10):
            sat[i, 0, q] = 0.0
        for j in range(1, w + 1):
            r, c = a0 + i - 1, b0 + j - 1
            if use[r, c]:
                x = float(j - 1)
                y = -float(i - 1)
                z = z_lo[r, c] - zref
                v0, v1, v2, v3 = 1.0, x, y, z
                v4, v5, v6, v7, v8, v9 = x * x, x * y, y * y, x * z, y * z, z * z
            else:
                v0 = v1 = v2 = v3 = v4 = v5 = v6 = v7 = v8 = v9 = 0.0
            sat[i, j, 0] = v0 + sat[i - 1, j, 0] + sat[i, j - 1, 0] - sat[i - 1, j - 1, 0]
            sat[i, j, 1] = v1 + sat[i - 1, j, 1] + sat[i, j - 1, 1] - sat[i - 1, j - 1, 1]
            sat[i, j, 2] = v2 + sat[i - 1, j, 2] + sat[i, j - 1, 2] - sat[i - 1, j - 1, 2]
            sat[i, j, 3] = v3 + sat[i - 1, j, 3] + sat[i, j - 1, 3] - sat[i - 1, j - 1, 3]
            sat[i, j, 4] = v4 + sat[i - 1, j, 4] + sat[i, j - 1, 4] - sat[i - 1, j - 1, 4]
            sat[i, j, 5] = v5 + sat[i - 1, j, 5] + sat[i, j - 1, 5] - sat[i - 1, j - 1, 5]
            sat[i, j, 6] = v6 + sat[i - 1, j, 6] + sat[i, j - 1, 6] - sat[i - 1, j - 1, 6]
            sat[i, j, 7] = v7 + sat[i - 1, j, 7] + sat[i, j - 1, 7] - sat[i - 1, j - 1, 7]
            sat[i, j, 8] = v8 + sat[i - 1, j, 8] + sat[i, j - 1, 8] - sat[i - 1, j - 1, 8]
            sat[i, j, 9] = v9 + sat[i - 1, j, 9] + sat[i, j - 1, 9] - sat[i - 1, j - 1, 9]
    m = np.empty(10)
    for r in range(r0, r1):
        i0, i1 = max(r - k, a0) - a0, min(r + k + 1, a1) - a0
        for c in range(c0, c1):
            j0, j1 = max(c - k, b0) - b0, min(c + k + 1, b1) - b0
            for q in range(10):
                m[q] = sat[i1, j1, q] - sat[i0, j1, q] - sat[i1, j0, q] + sat[i0, j0, q]
            cnt_w = m[0]
            ok = cnt_w >= MIN_FIT_CELLS
            if ok:
                # Centre the moments on the cell (xc, yc) for a well-posed 3 x 3 system.
                xc = float(c - b0)
                yc = -float(r - a0)
                sx = m[1] - cnt_w * xc
                sy = m[2] - cnt_w * yc
                sxx = m[4] - 2 * xc * m[1] + cnt_w * xc * xc
                syy = m[6] - 2 * yc * m[2] + cnt_w * yc * yc
                sxy = m[5] - xc * m[2] - yc * m[1] + cnt_w * xc * yc
                sz = m[3]
                sxz = m[7] - xc * m[3]
                syz = m[8] - yc * m[3]
                # [[n, sx, sy], [sx, sxx, sxy], [sy, sxy, syy]] (a, b, c) = (sz, sxz, syz).
                c00 = sxx * syy - sxy * sxy
                c01 = sx * syy - sxy * sy
                c02 = sx * sxy - sxx * sy
                det = cnt_w * c00 - sx * c01 + sy * c02
                ok = abs(det) > 1e-9
            if not ok:
                slope[r, c] = np.nan
                rough[r, c] = np.nan
                plane[r, c, 0] = np.nan
                continue
            pa = (sz * c00 - sx * (sxz * syy - sxy * syz) + sy * (sxz * sxy - sxx * syz)) / det
            pb = (cnt_w * (sxz * syy - syz * sxy) - sz * c01 + sy * (sx * syz - sxz * sy)) / det
            pc = (cnt_w * (sxx * syz - sxy * sxz) - sx * (sx * syz - sxz * sy) + sz * c02) / det
            # Residual sum of squares: sum z^2 - theta . (sz, sxz, syz) (normal equations).
            rss = max(m[9] - (pa * sz + pb * sxz + pc * syz), 0.0)
            gx = pb / cell
            gy = pc / cell
            slope[r, c] = math.atan(math.sqrt(gx * gx + gy * gy))
            rough[r, c] = math.sqrt(rss / cnt_w)
            plane[r, c, 0] = pa + zref
            plane[r, c, 1] = gx
            plane[r, c, 2] = gy


@numba.njit(cache=True)
def _hazards(z_lo: np.ndarray, z_hi: np.ndarray, sensed: np.ndarray, plane: np.ndarray,
             r0: int, r1: int, c0: int, c1: int, step_max: float, both: bool,
             step: np.ndarray, obstacle: np.ndarray) -> int:
    """How far each sensed cell's points stand above (and with ``both``, fall below) its
    plane (``step``, m; 0 where no plane); the cells beyond ``step_max`` are the obstacles of
    the box (set afresh). Returns how many."""
    count = 0
    for r in range(r0, r1):
        for c in range(c0, c1):
            if not sensed[r, c] or not np.isfinite(plane[r, c, 0]):
                step[r, c] = 0.0
                obstacle[r, c] = False
                continue
            p = plane[r, c, 0]
            s = z_hi[r, c] - p
            if both:
                s = max(s, p - z_lo[r, c])
            step[r, c] = s
            obstacle[r, c] = s > step_max
            if s > step_max:
                count += 1
    return count


@numba.njit(cache=True)
def _steep_and_known(slope: np.ndarray, sensed: np.ndarray, traversed: np.ndarray,
                     obstacle: np.ndarray, max_slope: float, r0: int, r1: int, c0: int,
                     c1: int, too_steep: np.ndarray, known: np.ndarray) -> None:
    """``too_steep`` over the box, then ``known`` over it grown by a cell: sensed or
    traversed, or a hole with at least FILL_NEIGHBOURS sensed hazard-free 8-neighbours and no
    hazardous one."""
    n = slope.shape[0]
    for r in range(r0, r1):
        for c in range(c0, c1):
            too_steep[r, c] = slope[r, c] > max_slope  # NaN compares False
    for r in range(max(r0 - 1, 0), min(r1 + 1, n)):
        for c in range(max(c0 - 1, 0), min(c1 + 1, n)):
            if sensed[r, c] or traversed[r, c]:
                known[r, c] = True
                continue
            good = 0
            bad = 0
            for dr in range(-1, 2):
                for dc in range(-1, 2):
                    rr, cc = r + dr, c + dc
                    if (dr == 0 and dc == 0) or rr < 0 or rr >= n or cc < 0 or cc >= n:
                        continue
                    if obstacle[rr, cc] or too_steep[rr, cc]:
                        bad += 1
                    elif sensed[rr, cc]:
                        good += 1
            known[r, c] = good >= FILL_NEIGHBOURS and bad == 0


@numba.njit(cache=True)
def _traverse(x: float, y: float, yaw: float, half_length: float, half_width: float,
              cx: float, cy: float, cell: float, traversed: np.ndarray, known: np.ndarray,
              blocking: np.ndarray) -> None:
    """The rover stands at the pose: cells whose centre lies under its rectangle are
    traversed (and no longer blocking); those within half a cell of it are known (the chassis
    covers part of them: anything there it would be touching)."""
    n = traversed.shape[0]
    half = (n - 1) / 2.0
    k = math.ceil(math.hypot(half_length, half_width) / cell) + 1
    c0 = int(np.rint((x - cx) / cell + half))
    r0 = int(np.rint(half - (y - cy) / cell))
    cs, sn = math.cos(yaw), math.sin(yaw)
    pad = 0.5 * cell
    for r in range(max(r0 - k, 0), min(r0 + k + 1, n)):
        for c in range(max(c0 - k, 0), min(c0 + k + 1, n)):
            dx = cx + (c - half) * cell - x
            dy = cy + (half - r) * cell - y
            f = abs(dx * cs + dy * sn)
            s = abs(-dx * sn + dy * cs)
            if f <= half_length + pad and s <= half_width + pad:
                known[r, c] = True
                if f <= half_length and s <= half_width:
                    traversed[r, c] = True
                    blocking[r, c] = False


class LocalMap:
    """The rolling local map (see the module doc), centred near ``center_xy_m`` at first."""

    def __init__(self, config: LocalMapConfig | None = None,
                 center_xy_m: tuple[float, float] = (0.0, 0.0)) -> None:
        self.config = cfg = config or LocalMapConfig()
        self.cell_m = float(cfg.cell_m)
        self.n = cfg.cells
        self._k = cfg.half_window
        self._max_slope_rad = math.radians(cfg.max_slope_deg)
        n = self.n
        self.z_lo = np.full((n, n), np.inf, np.float64)
        self.z_hi = np.full((n, n), -np.inf, np.float64)
        self.sensed = np.zeros((n, n), bool)
        self.traversed = np.zeros((n, n), bool)
        self.slope_rad = np.full((n, n), np.nan)
        self.rough_m = np.full((n, n), np.nan)
        self.step_m = np.zeros((n, n))
        self._plane = np.full((n, n, 3), np.nan)
        self._sat = np.zeros((n + 1, n + 1, 10))
        self.obstacle = np.zeros((n, n), bool)
        self.blocking = np.zeros((n, n), bool)  # obstacles less the cells it stood on
        self.too_steep = np.zeros((n, n), bool)
        self.known = np.zeros((n, n), bool)
        # Hazard cells already handed on (to the global map): only new ones are reported.
        self._reported = np.zeros((n, n), bool)
        self.frame = GridFrame((n, n), self.cell_m, self._lattice(center_xy_m))
        self.points_total = 0
        self.shifts = 0
        self.version = 0  # bumped by every change (readers cache what they derive)

    # ---- geometry ----------------------------------------------------------------------------
    def _lattice(self, xy: tuple[float, float]) -> tuple[float, float]:
        """A window centre on the lattice: a multiple of the cell size (cell corners)."""
        c = self.cell_m
        return (round(xy[0] / c) * c, round(xy[1] / c) * c)

    def recentre(self, xy_m: tuple[float, float]) -> bool:
        """Move the window to centre near ``xy_m`` when it is more than ``recentre_m`` off;
        cells still inside keep their contents, new ones are unknown. True if it moved."""
        cx, cy = self.frame.center_xy_m
        if max(abs(xy_m[0] - cx), abs(xy_m[1] - cy)) <= self.config.recentre_m:
            return False
        new = self._lattice(xy_m)
        dc = round((new[0] - cx) / self.cell_m)
        dr = round((cy - new[1]) / self.cell_m)
        n = self.n
        for name, fill in (("z_lo", np.inf), ("z_hi", -np.inf), ("sensed", False),
                           ("traversed", False), ("slope_rad", np.nan), ("rough_m", np.nan),
                           ("step_m", 0.0), ("obstacle", False), ("blocking", False),
                           ("too_steep", False),
                           ("known", False), ("_reported", False), ("_plane", np.nan)):
            old = getattr(self, name)
            out = np.full_like(old, fill)
            # New cell (r, c) is old cell (r + dr, c + dc).
            r0, r1 = max(0, -dr), min(n, n - dr)
            c0, c1 = max(0, -dc), min(n, n - dc)
            if r0 < r1 and c0 < c1:
                out[r0:r1, c0:c1] = old[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
            setattr(self, name, out)
        self.frame = GridFrame((n, n), self.cell_m, new)
        self.shifts += 1
        self.version += 1
        return True

    # ---- filling -----------------------------------------------------------------------------
    def add_points(self, points_m: np.ndarray) -> tuple[int, int, int, int] | None:
        """Add sensed points ``(K, 3)`` (site m; NaN rows ignored) and re-evaluate the cells
        near them. Returns the box ``(r0, r1, c0, c1)`` of cells touched (None: none)."""
        pts = np.ascontiguousarray(np.atleast_2d(np.asarray(points_m, dtype=np.float64)))
        if pts.size == 0:
            return None
        if pts.ndim != 2 or pts.shape[1] < 3:
            raise InputError(f"points: expected (K, 3) site metres, got shape {pts.shape}")
        box = np.array([self.n, -1, self.n, -1], dtype=np.int64)
        cx, cy = self.frame.center_xy_m
        self.points_total += int(_insert(pts, cx, cy, self.cell_m, self.n, self.z_lo, self.z_hi,
                                         self.sensed, box))
        if box[1] < 0:
            return None
        b = (int(box[0]), int(box[1]), int(box[2]), int(box[3]))
        self._evaluate(b)
        self.version += 1
        return b

    def mark_traversed(self, x_m: float, y_m: float, yaw_rad: float, half_length_m: float,
                       half_width_m: float) -> None:
        """The rover stands here: the cells under its chassis (and within half a cell of it)
        are known ground, and those under it no obstacle to it (whatever is there it is
        already over)."""
        cx, cy = self.frame.center_xy_m
        _traverse(float(x_m), float(y_m), float(yaw_rad), float(half_length_m),
                  float(half_width_m), cx, cy, self.cell_m, self.traversed, self.known,
                  self.blocking)
        self.version += 1

    def _evaluate(self, box: tuple[int, int, int, int]) -> None:
        """Plane, slope, roughness, steps and hazards of the cells within the window's reach
        of ``box``: a plane through every sensed cell finds what stands up out of it (rocks
        tilt and lift a plane under them, so a hole is not judged by it); a second plane,
        without those, is the ground: whatever stands above or falls below it by more than
        ``step_max_m`` is an obstacle."""
        k, n = self._k, self.n
        r0, r1 = max(box[0] - k, 0), min(box[1] + k, n)
        c0, c1 = max(box[2] - k, 0), min(box[3] + k, n)
        step_max = float(self.config.step_max_m)
        _plane_fit(self.z_lo, self.sensed, k, r0, r1, c0, c1, self.cell_m, self._sat,
                   self.slope_rad, self.rough_m, self._plane)
        if _hazards(self.z_lo, self.z_hi, self.sensed, self._plane, r0, r1, c0, c1, step_max,
                    False, self.step_m, self.obstacle):
            _plane_fit(self.z_lo, self.sensed & ~self.obstacle, k, r0, r1, c0, c1,
                       self.cell_m, self._sat, self.slope_rad, self.rough_m, self._plane)
        _hazards(self.z_lo, self.z_hi, self.sensed, self._plane, r0, r1, c0, c1, step_max,
                 True, self.step_m, self.obstacle)
        _steep_and_known(self.slope_rad, self.sensed, self.traversed, self.obstacle,
                         self._max_slope_rad, r0, r1, c0, c1, self.too_steep, self.known)
        win = (slice(r0, r1), slice(c0, c1))
        self.blocking[win] = self.obstacle[win] & ~self.traversed[win]

    # ---- reading -----------------------------------------------------------------------------
    @property
    def slope_deg(self) -> np.ndarray:
        return np.degrees(self.slope_rad)

    def new_obstacles(self) -> np.ndarray:
        """Site centres ``(k, 2)`` of the obstacle cells not reported before; they count as
        reported from now on."""
        new = self.obstacle & ~self._reported
        if not new.any():
            return np.zeros((0, 2))
        self._reported |= new
        return self.frame.rc_to_xy(np.argwhere(new))

    def too_steep_at(self, xy_m: np.ndarray) -> np.ndarray:
        """True for the site points ``(k, 2)`` on too-steep cells (False off the window)."""
        rc = self.frame.xy_to_rc(np.asarray(xy_m, dtype=np.float64).reshape(-1, 2))
        ok = self.frame.inside_rc(rc)
        out = np.zeros(len(rc), bool)
        out[ok] = self.too_steep[rc[ok, 0], rc[ok, 1]]
        return out

    def cell_of(self, xy_m: tuple[float, float]) -> tuple[int, int] | None:
        """The cell under ``xy_m``, or None off the window (``GridFrame.xy_to_rc`` on two
        floats: this runs every control step)."""
        cx, cy = self.frame.center_xy_m
        half = (self.n - 1) / 2.0
        c = round((xy_m[0] - cx) / self.cell_m + half)
        r = round(half - (xy_m[1] - cy) / self.cell_m)
        if not (0 <= r < self.n and 0 <= c < self.n):
            return None
        return r, c
