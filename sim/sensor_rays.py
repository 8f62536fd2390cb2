"""The hazard cameras' ray kernels (numba; ``sim.sensors`` casts with them): the bilinear
heightfield's height at a point, a ray marched over the heightfield cell by cell (a quadratic
in each), rays against half-buried ellipsoid rocks in closed form, and the nearer hit of the
two with its point and height above the ground. Units: m; site frame."""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _height(elev: np.ndarray, x0: float, y0: float, mpp: float, x: float, y: float) -> float:
    """Bilinear height at site (x, y); (x0, y0) is the site position of elev[0, 0] (NW)."""
    h, w = elev.shape
    col = min(max((x - x0) / mpp, 0.0), w - 1.0)
    row = min(max((y0 - y) / mpp, 0.0), h - 1.0)
    c0 = min(int(col), w - 2)
    r0 = min(int(row), h - 2)
    fc = col - c0
    fr = row - r0
    top = elev[r0, c0] * (1.0 - fc) + elev[r0, c0 + 1] * fc
    bot = elev[r0 + 1, c0] * (1.0 - fc) + elev[r0 + 1, c0 + 1] * fc
    return top * (1.0 - fr) + bot * fr


@numba.njit(cache=True, inline="always")
def _first_root(a0: float, a1: float, a2: float, lo: float, hi: float) -> float:
    """Least t in [lo, hi] where a0 + a1 t + a2 t^2 <= 0, given it is > 0 at lo; inf if
    none."""
    if abs(a2) < 1e-12:
        if a1 >= 0.0:
            return np.inf
        t = -a0 / a1
        return t if t <= hi else np.inf
    disc = a1 * a1 - 4.0 * a2 * a0
    if disc < 0.0:
        return np.inf
    q = math.sqrt(disc)
    t1 = (-a1 - q) / (2.0 * a2)
    t2 = (-a1 + q) / (2.0 * a2)
    if t1 > t2:
        t1, t2 = t2, t1
    for t in (t1, t2):
        if lo <= t <= hi:
            return t
    return np.inf


@numba.njit(cache=True)
def _march(origin: np.ndarray, dirs: np.ndarray, elev: np.ndarray, x0: float, y0: float,
           mpp: float, range_m: float) -> np.ndarray:
    """Distance along each ray to its first crossing below the bilinear heightfield surface
    (what ``_height`` evaluates), within ``range_m``; inf if none, or if the ray leaves the
    heightfield first. Exact: the ray visits the cells it crosses (Amanatides & Woo 1987)
    and, in each, the height under it is a quadratic in the distance along it."""
    h, w = elev.shape
    n = dirs.shape[0]
    out = np.full(n, np.inf)
    col0 = (origin[0] - x0) / mpp
    row0 = (y0 - origin[1]) / mpp
    oz = origin[2]
    for i in range(n):
        dx, dy, dz = dirs[i, 0], dirs[i, 1], dirs[i, 2]
        dc = dx / mpp  # cells per metre along the ray
        dr = -dy / mpp
        if not (0.0 <= col0 <= w - 1.0 and 0.0 <= row0 <= h - 1.0):
            continue
        c = min(int(col0), w - 2)
        r = min(int(row0), h - 2)
        step_c = 1 if dc > 0 else -1
        step_r = 1 if dr > 0 else -1
        # Distance along the ray to the next column / row boundary, and between boundaries.
        if dc != 0.0:
            tn_c = ((c + (1 if dc > 0 else 0)) - col0) / dc
            dt_c = abs(1.0 / dc)
        else:
            tn_c = np.inf
            dt_c = np.inf
        if dr != 0.0:
            tn_r = ((r + (1 if dr > 0 else 0)) - row0) / dr
            dt_r = abs(1.0 / dr)
        else:
            tn_r = np.inf
            dt_r = np.inf
        t_in = 0.0
        while t_in < range_m:
            t_out = min(tn_c, tn_r, range_m)
            z00 = elev[r, c]
            z01 = elev[r, c + 1]
            z10 = elev[r + 1, c]
            z11 = elev[r + 1, c + 1]
            b = z01 - z00
            cc = z10 - z00
            d = z00 - z01 - z10 + z11
            fc0 = col0 - c
            fr0 = row0 - r
            h0 = z00 + b * fc0 + cc * fr0 + d * fc0 * fr0
            h1 = b * dc + cc * dr + d * (fc0 * dr + fr0 * dc)
            h2 = d * dc * dr
            # Ray height above the surface: (oz - h0) + (dz - h1) t - h2 t^2.
            a0 = oz - h0
            a1 = dz - h1
            a2 = -h2
            if a0 + a1 * t_in + a2 * t_in * t_in <= 0.0:
                out[i] = t_in
                break
            t = _first_root(a0, a1, a2, t_in, t_out)
            if t < np.inf:
                out[i] = t
                break
            if t_out >= range_m:
                break
            if tn_c < tn_r:
                c += step_c
                tn_c += dt_c
                if c < 0 or c > w - 2:
                    break
            else:
                r += step_r
                tn_r += dt_r
                if r < 0 or r > h - 2:
                    break
            t_in = t_out
    return out


@numba.njit(cache=True)
def _cast_ellipsoids(origin: np.ndarray, dirs: np.ndarray, centres: np.ndarray,
                     rot: np.ndarray, semi: np.ndarray, near: np.ndarray, range_m: float,
                     dist: np.ndarray, which: np.ndarray) -> None:
    """Nearest intersection (within ``range_m``) of each ray with the ellipsoids ``near``
    (indices into ``centres`` (m, 3), ``rot`` (m, 9) row-major body-to-world, ``semi`` (m, 3)
    semi-axes): writes ``dist`` (inf: none) and ``which`` (the ellipsoid's index, -1)."""
    n = dirs.shape[0]
    for i in range(n):
        dist[i] = np.inf
        which[i] = -1
    for k in range(near.shape[0]):
        j = near[k]
        r = rot[j]
        ox = origin[0] - centres[j, 0]
        oy = origin[1] - centres[j, 1]
        oz = origin[2] - centres[j, 2]
        # Ray origin in the ellipsoid's frame, scaled to the unit sphere (R^T v / semi).
        lx = (r[0] * ox + r[3] * oy + r[6] * oz) / semi[j, 0]
        ly = (r[1] * ox + r[4] * oy + r[7] * oz) / semi[j, 1]
        lz = (r[2] * ox + r[5] * oy + r[8] * oz) / semi[j, 2]
        c = lx * lx + ly * ly + lz * lz - 1.0
        for i in range(n):
            dx, dy, dz = dirs[i, 0], dirs[i, 1], dirs[i, 2]
            ux = (r[0] * dx + r[3] * dy + r[6] * dz) / semi[j, 0]
            uy = (r[1] * dx + r[4] * dy + r[7] * dz) / semi[j, 1]
            uz = (r[2] * dx + r[5] * dy + r[8] * dz) / semi[j, 2]
            a = ux * ux + uy * uy + uz * uz
            b = lx * ux + ly * uy + lz * uz
            disc = b * b - a * c
            if disc < 0.0:
                continue
            t = (-b - math.sqrt(disc)) / a
            if t < 0.0:  # origin inside (never for a camera): the far root
                t = (-b + math.sqrt(disc)) / a
            if 0.0 <= t < dist[i] and t <= range_m:
                dist[i] = t
                which[i] = j


@numba.njit(cache=True)
def _resolve(origin: np.ndarray, dirs: np.ndarray, d_rock: np.ndarray, g_rock: np.ndarray,
             d_ground: np.ndarray, terrain_gid: int, min_range_m: float, elev: np.ndarray,
             x0: float, y0: float, mpp: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per ray, the nearer of the rock cast (``d_rock``, geom ``g_rock``, -1 none) and the
    ground march ``d_ground`` (inf none; geom ``terrain_gid``). Returns distance, geom id,
    point, height of the point above the ground under it, and whether the ray was blocked
    nearer than ``min_range_m`` (no point then: distance inf, geom -1, NaN)."""
    n = dirs.shape[0]
    dist = np.full(n, np.inf)
    gid = np.full(n, -1, dtype=np.int32)
    pts = np.full((n, 3), np.nan)
    above = np.full(n, np.nan)
    too_near = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        dr = d_rock[i]
        dg = d_ground[i]
        if dr < dg:
            d, g = dr, g_rock[i]
        elif np.isfinite(dg):
            d, g = dg, terrain_gid
        else:
            continue
        if d < min_range_m:
            too_near[i] = True
            continue
        dist[i] = d
        gid[i] = g
        px = origin[0] + d * dirs[i, 0]
        py = origin[1] + d * dirs[i, 1]
        pz = origin[2] + d * dirs[i, 2]
        pts[i, 0], pts[i, 1], pts[i, 2] = px, py, pz
        above[i] = pz - _height(elev, x0, y0, mpp, px, py)
    return dist, gid, pts, above, too_near
