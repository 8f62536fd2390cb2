"""Slope and step of an elevation grid over a footprint, by a least-squares plane per cell.

Over a ``w x w`` window of cells (``w`` odd) centred on each cell, the least-squares plane
``z = a + gx x + gy y`` has ``a`` the window's mean and ``gx = sum(x z) / sum(x^2)`` (likewise
``gy``): with a symmetric window this is a separable filter (a ramp along one axis, a box along
the other). The slope is ``atan(|grad|)``, what a rigid body standing on that patch tilts by.

The *step* of a cell is the largest deviation of the window's elevations from that plane
(``max |z - plane|``): a bump or hole the footprint straddles, the rover's measure of
roughness (after the "step" hazard of Mars rover terrain assessment, which compares it with
the clearance). It is exact: the maximum over the footprint's ``w^2`` cells.

The plane comes from the separable filters (``cv2.sepFilter2D``); slope and step from it in
one compiled pass (numba, both cores).

Edges: the grid is mirrored (``BORDER_REFLECT_101``), so slopes in the outermost ``w // 2``
cells are biased toward zero; planning keeps the lander and its LZ band inside the image.
"""

from __future__ import annotations

import math

import cv2
import numba as nb
import numpy as np

from planner.core.errors import InputError

BORDER = cv2.BORDER_REFLECT_101
RAD_TO_DEG = np.float32(180.0 / math.pi)


def window_cells(baseline_m: float, mpp: float) -> int:
    """Odd window side in cells covering ``baseline_m`` at ``mpp`` (at least 3)."""
    if not (math.isfinite(baseline_m) and baseline_m > 0 and math.isfinite(mpp) and mpp > 0):
        raise InputError(f"slope baseline must be > 0 m on a grid of > 0 m cells, got "
                         f"{baseline_m} m at {mpp} m/px")
    w = max(3, round(baseline_m / mpp))
    return w if w % 2 else w + 1


def _check(z: np.ndarray) -> np.ndarray:
    a = np.asarray(z, dtype=np.float32)
    if a.ndim != 2 or min(a.shape) < 2 or not np.isfinite(a).all():
        raise InputError(f"elevation must be a finite 2-D grid of at least 2 x 2 cells, got "
                         f"shape {a.shape}")
    return np.ascontiguousarray(a)


def plane_gradient(z: np.ndarray, mpp: float, window: int) -> tuple[np.ndarray, np.ndarray]:
    """``(gx, gy)`` float32, the least-squares plane's gradient (dz/dx east, dz/dy north, m/m)
    over a ``window x window`` footprint (odd) at every cell."""
    a = _check(z)
    if window < 3 or window % 2 == 0:
        raise InputError(f"plane window must be an odd number of cells >= 3, got {window}")
    h = window // 2
    x = np.arange(-h, h + 1, dtype=np.float64)
    ramp = (x / (np.sum(x * x) * window * mpp)).astype(np.float32)
    box = np.ones(window, dtype=np.float32)
    gx = cv2.sepFilter2D(a, cv2.CV_32F, ramp, box, borderType=BORDER)
    # Rows grow southward: north is minus the row-wise gradient.
    gy = -cv2.sepFilter2D(a, cv2.CV_32F, box, ramp, borderType=BORDER)
    return gx, gy


@nb.njit(cache=True, parallel=True)
def _slope_kernel(gx, gy):  # pragma: no cover - compiled
    rows, cols = gx.shape
    out = np.empty((rows, cols), dtype=np.float32)
    for r in nb.prange(rows):
        for c in range(cols):
            out[r, c] = math.atan(math.sqrt(gx[r, c] ** 2 + gy[r, c] ** 2)) * RAD_TO_DEG
    return out


def slope_deg(z: np.ndarray, mpp: float, baseline_m: float) -> np.ndarray:
    """Slope [deg] (float32) of the plane fitted over a ``baseline_m`` square footprint
    centred on each cell of the elevation grid ``z`` (m, cells ``mpp`` m)."""
    gx, gy = plane_gradient(z, mpp, window_cells(baseline_m, mpp))
    return _slope_kernel(gx, gy)


@nb.njit(cache=True, parallel=True)
def _surface_kernel(pad, h, mpp, gx, gy, mean):  # pragma: no cover - compiled
    rows, cols = gx.shape
    slope = np.empty((rows, cols), dtype=np.float32)
    step = np.empty((rows, cols), dtype=np.float32)
    for r in nb.prange(rows):
        for c in range(cols):
            m = mean[r, c]
            ax = gx[r, c]
            ay = gy[r, c]
            bx = ax * mpp
            by = ay * mpp
            worst = np.float32(0.0)
            for dr in range(-h, h + 1):
                base = m - dr * by  # the plane on row r + dr (north is -row)
                for dc in range(-h, h + 1):
                    d = abs(pad[r + h + dr, c + h + dc] - (base + dc * bx))
                    if d > worst:
                        worst = d
            step[r, c] = worst
            slope[r, c] = math.atan(math.sqrt(ax * ax + ay * ay)) * RAD_TO_DEG
    return slope, step


def slope_and_step(z: np.ndarray, mpp: float, baseline_m: float) -> tuple[np.ndarray,
                                                                          np.ndarray]:
    """``(slope_deg, step_m)`` float32 over the ``baseline_m`` footprint of every cell (the
    same plane for both; see the module doc)."""
    a = _check(z)
    w = window_cells(baseline_m, mpp)
    h = w // 2
    gx, gy = plane_gradient(a, mpp, w)
    mean = cv2.boxFilter(a, cv2.CV_32F, (w, w), normalize=True, borderType=BORDER)
    pad = cv2.copyMakeBorder(a, h, h, h, h, BORDER)
    return _surface_kernel(pad, h, np.float32(mpp), gx, gy, mean)


def step_m(z: np.ndarray, mpp: float, baseline_m: float) -> np.ndarray:
    """Step [m] (float32): the largest ``|z - plane|`` over the ``baseline_m`` footprint of
    each cell, the plane fitted over the same footprint."""
    return slope_and_step(z, mpp, baseline_m)[1]
