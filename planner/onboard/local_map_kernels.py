"""The local map's kernels (numba): dropping points into cells, the plane fit over the
footprint window from integral images, steps and obstacles, too-steep and known cells, and
the cells under the rover. ``planner.onboard.local_map.LocalMap`` calls them on the box of
cells new points touched (see its module doc)."""

from __future__ import annotations

import math

import numba
import numpy as np

MIN_FIT_CELLS = 6  # known cells a plane needs (of the 49 of a 7 x 7 window)
FILL_NEIGHBOURS = 6  # known, hazard-free 8-neighbours that fill a one-cell hole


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
             r0: int, r1: int, c0: int, c1: int, step_max: float, both: bool, cell: float,
             step: np.ndarray, obstacle: np.ndarray) -> int:
    """How far each sensed cell's points stand above (and with ``both``, fall below) its
    plane, or above the lowest of its sensed 8-neighbours once the plane's gradient is taken
    out, the larger (``step``, m; 0 where no plane); the cells beyond ``step_max`` are the
    obstacles of the box (set afresh). Returns how many.

    The neighbours' part is for a rock in a hollow: the plane over the footprint window
    bridges the hollow and stands above its floor, so it hides part of the rock's height (a
    0.19 m rock in a 0.15 m deep hollow stood 0.11 m above it and was driven into); the
    ground right beside the rock shows its height."""
    n = z_lo.shape[0]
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
            gx, gy = plane[r, c, 1] * cell, plane[r, c, 2] * cell  # rise per cell
            # A cell's points spread over its width: on a plane its highest point and a
            # neighbour's lowest are up to this much further apart than the centres' rise.
            spread = abs(gx) + abs(gy)
            for dr in range(-1, 2):
                for dc in range(-1, 2):
                    rr, cc = r + dr, c + dc
                    if (dr == 0 and dc == 0) or rr < 0 or rr >= n or cc < 0 or cc >= n:
                        continue
                    if not sensed[rr, cc]:
                        continue
                    # The plane's rise from the neighbour to this cell (x = col, y = -row).
                    rise = -gx * dc + gy * dr
                    s = max(s, z_hi[r, c] - z_lo[rr, cc] - rise - spread)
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
