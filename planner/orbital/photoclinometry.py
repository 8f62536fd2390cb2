"""Photoclinometry: a heightfield from the orbital image itself, by shape from shading along the
sun azimuth scaled by the sun elevation (see ``photoclinometry``), for simulating a plan made on
a real image when no elevation model is given (``planner.orbital.dem``).

Azimuths follow ``planner.core.illumination``: degrees clockwise from north (image up), the
direction *toward* the sun.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import scipy.fft

from planner.core.errors import InputError

# The inversion must use the very photometric model the renderer uses (McEwen 1996).
from planner.core.illumination import lunar_lambert_L as _lunar_lambert_L
from planner.core.illumination import reflectance as _reflectance
from planner.core.illumination import sweep_frame

# Kept importable from here (the command line reads DEMs and describes sources through this
# module).
from planner.orbital.dem import describe_source, load_dem

__all__ = ["PHOTOMETRY", "SUN_ELEVATION_RANGE_DEG", "describe_source", "integrate_sun_slope",
           "load_dem", "photoclinometry", "shading_table"]

PHOTOMETRY = ("lunar-lambert", "lambert")
SUN_ELEVATION_RANGE_DEG = (0.5, 80.0)  # at a high sun shading carries no slope sign


def shading_table(sun_elevation_deg: float, photometry: str = "lunar-lambert",
                  max_slope_deg: float = 35.0, n: int = 2001) -> tuple[np.ndarray, np.ndarray]:
    """``(theta_rad, ratio)``: brightness relative to flat ground of a facet tilted by
    ``theta`` in the sun's vertical plane (positive: rising toward the sun, so facing away from
    it), seen from nadir. ``ratio`` is strictly decreasing over the returned range, which stops
    short of self-shadow (``theta = e``) and of the brightest tilt (``theta = e - 90 deg``)."""
    e = math.radians(sun_elevation_deg)
    lim = math.radians(max_slope_deg)
    lo = max(-lim, e - math.pi / 2 + 1e-3)
    hi = min(lim, e - 1e-3)
    theta = np.linspace(lo, hi, n)
    big_l = _lunar_lambert_L(90.0 - sun_elevation_deg)  # nadir view: phase = 90 deg - e
    flat = _reflectance(np.array(math.sin(e)), np.array(1.0), photometry, big_l)
    ratio = _reflectance(np.sin(e - theta), np.cos(theta), photometry, big_l) / flat
    if not np.all(np.diff(ratio) < 0):  # pragma: no cover - guaranteed by the range chosen
        raise AssertionError("shading table is not monotonic")
    return theta, ratio



def _dct2(a: np.ndarray) -> np.ndarray:
    return scipy.fft.dctn(a, type=2, norm="ortho")


def _idct2(a: np.ndarray) -> np.ndarray:
    return scipy.fft.idctn(a, type=2, norm="ortho")


def _eigen(shape: tuple[int, int], mpp: float, cross_weight: float, damp: float) -> np.ndarray:
    # The Neumann forward-difference Laplacian is diagonal in the DCT-II basis, eigenvalues
    # (2 sin(pi k / 2N) / mpp)^2 per axis: the w = 1 system is solved exactly by two transforms.
    rows, cols = shape
    kt = (2.0 * np.sin(np.pi * np.arange(cols) / (2 * cols)) / mpp) ** 2
    kn = (2.0 * np.sin(np.pi * np.arange(rows) / (2 * rows)) / mpp) ** 2
    return kt[None, :] + cross_weight * kn[:, None] + damp


def _dt_transpose(y: np.ndarray, mpp: float) -> np.ndarray:
    """Adjoint of the along-row forward difference: (rows, cols - 1) -> (rows, cols)."""
    out = np.zeros((y.shape[0], y.shape[1] + 1))
    out[:, :-1] -= y
    out[:, 1:] += y
    return out / mpp


def _solve_direct(p: np.ndarray, mpp: float, cross_weight: float, damp: float) -> np.ndarray:
    rhs = _dt_transpose(0.5 * (p[:, 1:] + p[:, :-1]), mpp)  # slope on each step
    return _idct2(_dct2(rhs) / _eigen(p.shape, mpp, cross_weight, damp))


def _solve_weighted(p: np.ndarray, w: np.ndarray, mpp: float, cross_weight: float,
                    damp: float, rtol: float, max_iter: int) -> np.ndarray:
    """Conjugate gradients on the weighted normal equations, preconditioned by the exact
    w = 1 solve (so the start is the unweighted answer and few iterations fix the rest)."""
    eig = _eigen(p.shape, mpp, cross_weight, damp)
    w_half = np.minimum(w[:, 1:], w[:, :-1])  # a step is known only if both ends are
    c = cross_weight / mpp

    def apply(z: np.ndarray) -> np.ndarray:
        out = _dt_transpose(w_half * ((z[:, 1:] - z[:, :-1]) / mpp), mpp)
        d_n = (z[1:, :] - z[:-1, :]) / mpp
        out[:-1, :] -= c * d_n
        out[1:, :] += c * d_n
        return out + damp * z

    def precond(r: np.ndarray) -> np.ndarray:
        return _idct2(_dct2(r) / eig)

    def dot(a: np.ndarray, b: np.ndarray) -> float:
        # numpy's pairwise sum, not BLAS: a threaded BLAS splits the sum by its thread count
        # (a Dask worker has one), and the stop test then ends on another iteration.
        return float(np.sum(a * b))

    b = _dt_transpose(w_half * 0.5 * (p[:, 1:] + p[:, :-1]), mpp)
    z = precond(b)
    r = b - apply(z)
    y = precond(r)
    d = y.copy()
    ry = dot(r, y)
    b_norm = math.sqrt(dot(b, b)) or 1.0
    for _ in range(max_iter):
        if math.sqrt(dot(r, r)) <= rtol * b_norm:
            break
        ad = apply(d)
        alpha = ry / dot(d, ad)
        z += alpha * d
        r -= alpha * ad
        y = precond(r)
        ry_new = dot(r, y)
        d = y + (ry_new / ry) * d
        ry = ry_new
    return z


def _block_mean(a: np.ndarray, f: int) -> np.ndarray:
    """Means of ``f x f`` blocks (the shape is a multiple of ``f``)."""
    return a.reshape(a.shape[0] // f, f, a.shape[1] // f, f).mean(axis=(1, 3))


def integrate_sun_slope(slope: np.ndarray, mpp: float, weight: np.ndarray | None = None,
                        cross_weight: float = 0.1, longest_m: float | None = None,
                        coarse_cells: int = 384, rtol: float = 1e-3,
                        max_iter: int = 60) -> np.ndarray:
    """Heights [m] from slopes ``dz/dt`` along +col (``t`` the distance along a row [m]).

    Regularised least squares on the grid (forward differences, mirror/Neumann edges):
    ``min sum w (D_t z - slope)^2 + cross_weight (D_n z)^2 + (2 pi / longest_m)^2 z^2``,
    with ``w`` = ``weight`` (1 = measured, 0 = unknown) on each along-row step.

    ``cross_weight`` = 1 is Frankot-Chellappa with the cross-track gradient set to zero (it
    halves round features); near 0 is plain profile integration (every row on its own, with
    drifting offsets between rows). A small weight damps exactly the row-to-row stripes, whose
    wavenumber is across the rows, and leaves along-row relief almost untouched. ``longest_m``
    damps the wavelengths the data cannot carry (it halves relief at that wavelength).

    With ``w`` = 1 the system is diagonal in the DCT-II basis and solved by two transforms.
    Unknown steps need conjugate gradients (preconditioned by that solve), which cost a pair
    of transforms per iteration: on grids over ``coarse_cells`` a side they run on block
    means (a block is unknown where a wall could cross it: >= 1/f of its cells unknown), and
    only the difference they make, smooth on the block scale, is added to the full-resolution
    unweighted solution.
    """
    p0 = np.asarray(slope, dtype=np.float64)
    rows, cols = p0.shape
    damp = (2.0 * np.pi / longest_m) ** 2 if longest_m else 1e-12
    free = weight is not None and not np.all(np.asarray(weight) > 0.5)
    f = math.ceil(max(rows, cols) / coarse_cells) if free else 1
    # Pad (flat, known) to sizes whose DCTs are fast: a prime side is ~20x slower.
    rp = f * scipy.fft.next_fast_len(math.ceil(rows / f), real=True)
    cp = f * scipy.fft.next_fast_len(math.ceil(cols / f), real=True)
    p = np.pad(p0, ((0, rp - rows), (0, cp - cols)))
    if not free:
        return _solve_direct(p, mpp, cross_weight, damp)[:rows, :cols]
    w = np.pad((np.asarray(weight) > 0.5).astype(np.float64),
               ((0, rp - rows), (0, cp - cols)), constant_values=1.0)
    if f == 1:
        return _solve_weighted(p, w, mpp, cross_weight, damp, rtol, max_iter)[:rows, :cols]
    z = _solve_direct(p, mpp, cross_weight, damp)
    pc = _block_mean(p, f)
    wc = (_block_mean(1.0 - w, f) < 1.0 / f).astype(np.float64)
    mc = mpp * f
    corr = (_solve_weighted(pc, wc, mc, cross_weight, damp, rtol, max_iter)
            - _solve_direct(pc, mc, cross_weight, damp))
    up = cv2.resize(corr.astype(np.float32), (cp, rp), interpolation=cv2.INTER_LINEAR)
    return (z + up)[:rows, :cols]


def photoclinometry(image: np.ndarray, mpp: float, sun_elevation_deg: float,
                    sun_azimuth_deg: float, albedo: np.ndarray | None = None, *,
                    photometry: str = "lunar-lambert", max_slope_deg: float = 35.0,
                    shadow_fraction: float = 0.12, flat_window_m: float = 200.0,
                    cross_weight: float = 0.03, long_factor: float = 2.0) -> np.ndarray:
    """A heightfield [m] (float32, image shape, median 0) by shape from shading.

    ``image``: 2-D uint8/uint16 (or float) orbital image, nadir, row 0 north, ``mpp`` m/px.
    ``sun_elevation_deg`` (0.5..80) and ``sun_azimuth_deg`` (clockwise from north, toward the
    sun). ``albedo``: optional relative albedo map (image shape, any scale); without it the
    albedo is taken as uniform over ``flat_window_m``.

    Method (single-image photoclinometry along the sun azimuth, cf. Kirk et al. 2003):

    1. Flat-ground brightness ``I_flat``: a local mean over ``flat_window_m`` of the lit
       pixels, twice, the second time with each pixel clipped to [0.5, 2] x the first estimate
       so bright ejecta and dark shadows do not bias it (compiled box filters). With
       ``albedo`` given, ``I_flat = albedo x`` the global median of ``I / albedo`` instead.
    2. Tilt in the sun plane from ``I / I_flat``: the photometric function (lunar-Lambert,
       McEwen 1991, with ``L`` at phase ``90 deg - e``; or Lambert ``cos i``) for a facet tilted
       by ``theta`` toward/away from the sun, inverted exactly through a monotone table
       (``shading_table``), clipped to +-``max_slope_deg``. For Lambert this is
       ``I / I_flat = sin(e - theta) / sin e``, whose linearisation is ``1 - theta cot e``.
    3. Shadow (``I < shadow_fraction I_flat``) has no shading information: it takes the slope
       of the grazing sun ray, ``tan e`` (rising toward the sun), so a shadow of length ``L``
       adds ``L tan e`` of relief -- the classic shadow-length height.
    4. Pixels brighter than the steepest sun-facing tilt (a pit's lit wall, bright ejecta)
       have an unknown slope and get no weight, so a shadow's rise can close on its far wall.
    5. Integration: the slope field is rotated so the sun lies along the columns and
       integrated by regularised least squares (``integrate_sun_slope``: cross-sun gradient
       pulled to zero with ``cross_weight``, wavelengths beyond ``long_factor x
       flat_window_m`` damped); the result is rotated back.

    Measured on the built-in scene (bench/bench_photoclinometry.py, sun el 30 az 125): up-sun
    slope correlation ~0.8 away from the pit at a 4 m baseline, crater depths ~0.8x truth
    (median; 95 % within a factor 2), ~2.5 s on 2560^2 on 2 cores.

    Limits: albedo variations read as slopes (fresh bright ejecta becomes a false rise on
    the sun side and a dip down-sun); cross-sun slopes are unobservable (a ridge running along
    the sun azimuth is invisible; relief is recovered mainly across the sun); shadows hold no
    information beyond their length; relief longer than ``flat_window_m`` is not recovered and
    the absolute height is unknown (the result has median 0), so heights far apart carry a
    long-wavelength error; the camera is assumed at nadir and ambient light is ignored.
    """
    img = np.asarray(image)
    if img.ndim != 2 or img.size == 0 or not (np.issubdtype(img.dtype, np.integer)
                                              or np.issubdtype(img.dtype, np.floating)):
        raise InputError(f"photoclinometry needs a 2-D grayscale image, got {img.dtype} "
                         f"array of shape {img.shape}")
    if not (math.isfinite(mpp) and mpp > 0):
        raise InputError(f"photoclinometry needs a positive pixel scale, got {mpp} m/px")
    lo, hi = SUN_ELEVATION_RANGE_DEG
    if not (math.isfinite(sun_elevation_deg) and lo <= sun_elevation_deg <= hi):
        raise InputError(f"photoclinometry needs a sun elevation in [{lo:g}, {hi:g}] deg, got "
                         f"{sun_elevation_deg}")
    if not math.isfinite(sun_azimuth_deg):
        raise InputError(f"sun azimuth must be a finite angle in deg, got {sun_azimuth_deg}")
    if photometry not in PHOTOMETRY:
        raise InputError(f"photometry must be one of {PHOTOMETRY}, got {photometry!r}")
    if not 0.0 < max_slope_deg < 80.0 or not 0.0 <= shadow_fraction < 1.0:
        raise InputError("max_slope_deg must be in (0, 80) and shadow_fraction in [0, 1)")
    if not flat_window_m > 0 or not cross_weight > 0:
        raise InputError("flat_window_m and cross_weight must be > 0")

    i = img.astype(np.float32)
    if albedo is not None:  # known albedo: no high-pass needed
        alb = np.asarray(albedo, dtype=np.float32)
        if alb.shape != i.shape or not np.all(np.isfinite(alb)) or np.any(alb <= 0):
            raise InputError(f"albedo must be a positive map of the image's shape {i.shape}")
        alb = alb / np.float32(np.median(alb))
        lit = i > 0.25 * np.float32(np.median(i))  # not shadow
        i_flat = alb * np.float32(np.median((i / alb)[lit])) if lit.any() else alb
    else:
        i_flat = _local_flat(i, mpp, flat_window_m)
    ratio = i / np.maximum(i_flat, np.float32(1e-6))

    theta_t, ratio_t = shading_table(sun_elevation_deg, photometry, max_slope_deg)
    # np.interp needs increasing x: the table is decreasing in theta.
    theta = np.interp(ratio, ratio_t[::-1], theta_t[::-1]).astype(np.float32)
    slope = np.tan(theta)
    shadow = ratio < shadow_fraction
    slope[shadow] = math.tan(math.radians(min(sun_elevation_deg, max_slope_deg)))
    # Brighter than the steepest sun-facing tilt allowed: a wall (or bright ejecta) whose
    # slope the shading cannot tell; left unknown, so a pit's near-vertical lit wall can take
    # the drop that its shadow implies.
    known = (ratio <= ratio_t[0]).astype(np.float32)

    # +col toward the sun, one spare cell around (the integration's mirror edges).
    m, size = sweep_frame(img.shape, sun_azimuth_deg, pad_px=1)
    # Outside the image the slope is unknown: zero (flat) and measured is the neutral prior.
    s_rot = cv2.warpAffine(slope, m, size, flags=cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
    w_rot = cv2.warpAffine(known, m, size, flags=cv2.INTER_NEAREST,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=1.0)
    z_rot = integrate_sun_slope(s_rot, mpp, weight=w_rot, cross_weight=cross_weight,
                                longest_m=long_factor * flat_window_m)
    z = cv2.warpAffine(z_rot.astype(np.float32), m, (img.shape[1], img.shape[0]),
                       flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                       borderMode=cv2.BORDER_REPLICATE)
    z -= np.float32(np.median(z))
    return z.astype(np.float32)


def _local_flat(i: np.ndarray, mpp: float, window_m: float) -> np.ndarray:
    """Robust local brightness of flat ground: masked box means (O(1) per pixel)."""
    k = max(3, round(window_m / mpp) | 1)  # odd box side [px]
    k = min(k, 2 * max(i.shape) + 1)

    def masked_mean(values: np.ndarray, weight: np.ndarray) -> np.ndarray:
        num = cv2.blur(values * weight, (k, k), borderType=cv2.BORDER_REFLECT)
        den = cv2.blur(weight, (k, k), borderType=cv2.BORDER_REFLECT)
        return num / np.maximum(den, np.float32(1e-6))

    med = np.float32(np.median(i))
    lit = (i > 0.25 * med).astype(np.float32)  # a first, crude shadow mask
    first = masked_mean(i, lit)
    first = np.where(first > 0, first, med).astype(np.float32)
    clipped = np.clip(i, 0.5 * first, 2.0 * first)
    lit = (i > 0.25 * first).astype(np.float32)
    second = masked_mean(clipped, lit)
    return np.where(second > 0, second, first).astype(np.float32)
