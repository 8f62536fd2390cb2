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

import numpy as np

from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.onboard.local_map_kernels import (
    _hazards,
    _insert,
    _plane_fit,
    _steep_and_known,
    _traverse,
)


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
                    False, self.cell_m, self.step_m, self.obstacle):
            _plane_fit(self.z_lo, self.sensed & ~self.obstacle, k, r0, r1, c0, c1,
                       self.cell_m, self._sat, self.slope_rad, self.rough_m, self._plane)
        _hazards(self.z_lo, self.z_hi, self.sensed, self._plane, r0, r1, c0, c1, step_max,
                 True, self.cell_m, self.step_m, self.obstacle)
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
