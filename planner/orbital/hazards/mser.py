"""Steps 1-3 of detection: MSER in both polarities, parts trimmed to their cores, and the
size, terrain and contrast filters (see ``planner.orbital.hazards``)."""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import cv2
import numba
import numpy as np

from planner.orbital.hazards.params import HazardParams
from planner.orbital.hazards.steep import background


def _mser_mask(img8: np.ndarray, min_area: int, max_area: int, delta: int,
               p: HazardParams) -> np.ndarray:
    """Union of the MSER regions of ``img8`` that are brighter than their surroundings."""
    mser = cv2.MSER_create(delta=delta, min_area=min_area, max_area=max_area,
                           max_variation=p.mser_max_variation,
                           min_diversity=p.mser_min_diversity)
    # OpenCV runs a dark pass then a bright pass (on the inverted image); pass2Only keeps the
    # bright one alone, so the caller picks the polarity by inverting the input.
    mser.setPass2Only(True)
    regions, _ = mser.detectRegions(img8)
    mask = np.zeros(img8.shape, bool)
    if len(regions):
        pts = np.concatenate(regions, axis=0)  # (n, 2) x=col, y=row
        del regions  # hundreds of thousands of small arrays: freed before the mask is used
        mask[pts[:, 1], pts[:, 0]] = True
    return mask


def noise_sigma(img8: np.ndarray) -> float:
    """Standard deviation of white noise in an image, grey levels (Immerkaer 1996: the mean
    absolute response of a Laplacian-difference kernel that cancels smooth structure)."""
    k = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], np.float32)
    resp = cv2.filter2D(img8.astype(np.float32), -1, k)[1:-1, 1:-1]
    return float(np.sqrt(np.pi / 2.0) * np.abs(resp).mean() / 6.0)


def _disc(radius_px: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius_px + 1, 2 * radius_px + 1))


@numba.njit(cache=True)
def _part_sums(parts, dring, bring, img, n, offset):  # pragma: no cover - compiled
    """One pass over the flat label image ``parts``: per label the sum of ``img`` over its
    cells, and the count and sum of ``img`` over its ring (free cells whose dilated dark
    label ``dring``, or bright label ``bring`` plus ``offset``, is that label). The sums are
    of integer grey levels, exact in float64 in any order: the same as bincount's."""
    sum_in = np.zeros(n)
    ring_n = np.zeros(n)
    ring_sum = np.zeros(n)
    for i in range(parts.size):
        lab = parts[i]
        v = np.float64(img[i])
        if lab != 0:
            sum_in[lab] += v
            continue
        d = np.int64(dring[i])
        if d > 0:
            ring_n[d] += 1.0
            ring_sum[d] += v
        b = np.int64(bring[i])
        if b > 0:
            ring_n[b + offset] += 1.0
            ring_sum[b + offset] += v
    return sum_in, ring_n, ring_sum


def _part_table(img8: np.ndarray, dark: np.ndarray, bright: np.ndarray, mpp: float,
                p: HazardParams) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Connected parts of each polarity on one label image (dark parts first) and their
    statistics: area, contrast against the ring just outside, bounding-box fill."""
    nd, dlab, dstat, _ = cv2.connectedComponentsWithStats(dark.astype(np.uint8), connectivity=8,
                                                          ltype=cv2.CV_32S)
    nb, blab, bstat, _ = cv2.connectedComponentsWithStats(bright.astype(np.uint8),
                                                          connectivity=8, ltype=cv2.CV_32S)
    # One label image, built in place (dark wins where both, as np.where would); blab is 0
    # off the bright cells already.
    parts = blab.copy()
    parts[bright] += nd - 1
    parts[dark] = dlab[dark]
    n = nd + nb - 1  # labels 0 (none), 1..nd-1 dark, nd..n-1 bright
    stats = np.concatenate([dstat, bstat[1:]], axis=0)
    is_dark = np.arange(n) < nd
    area = stats[:, cv2.CC_STAT_AREA].astype(np.float64)
    area[0] = 0.0
    # Ring: cells within ring_px of a part and in no part, per polarity (a dilated label
    # image gives a contested cell to the higher label: one image for both polarities would
    # hand a shadow's ring to the lit wall beside it). Labels through a float32 dilation
    # (exact below 2**24 labels).
    disc = _disc(p.ring_px)
    dring = cv2.dilate(dlab.astype(np.float32), disc)
    bring = cv2.dilate(blab.astype(np.float32), disc)
    sum_in, ring_n, ring_sum = _part_sums(parts.ravel(), dring.ravel(), bring.ravel(),
                                          np.ascontiguousarray(img8).ravel(), n, nd - 1)
    del dring, bring
    mean_in = sum_in / np.maximum(area, 1)
    ring_n[0] = ring_sum[0] = 0.0
    ring_mean = ring_sum / np.maximum(ring_n, 1)
    # A part wholly enclosed by other parts (a shadow-filled bowl inside its lit wall and
    # halo) has no free cell in its ring: its surroundings are then the plain's level around
    # it (the free cells' Gaussian average, as in the steep-wall test), an average of about
    # 4 pi sigma^2 cells.
    enclosed = (ring_n == 0) & (area > 0)
    if enclosed.any():
        flat = np.flatnonzero(parts)
        pl = parts.ravel()[flat]
        back = background(img8.astype(np.float32), parts == 0, p.background_sigma_px)
        level = np.bincount(pl, weights=back.ravel()[flat], minlength=n) / np.maximum(area, 1)
        ring_mean = np.where(enclosed, level, ring_mean)
        ring_n = np.where(enclosed, 4.0 * np.pi * p.background_sigma_px**2, ring_n)
    contrast = np.where(is_dark, ring_mean - mean_in, mean_in - ring_mean)
    box = (stats[:, cv2.CC_STAT_WIDTH] * stats[:, cv2.CC_STAT_HEIGHT]).astype(np.float64)
    table = {"area": area, "is_dark": is_dark, "contrast": contrast, "ring_n": ring_n,
             "ring_mean": ring_mean,
             "fill": area / np.maximum(box, 1), "diam_m": 2.0 * np.sqrt(area / np.pi) * mpp}
    return parts, is_dark, table


def candidate_parts(img8: np.ndarray, mpp: float, p: HazardParams
                     ) -> tuple[np.ndarray, np.ndarray, float, int, int]:
    """Steps 1-3: MSER both polarities, parts trimmed to their cores, size/terrain/contrast
    filters. Returns the kept ``dark`` and ``bright`` cell masks, the noise sigma (grey
    levels) and the numbers of parts dropped as terrain and as faint."""
    # Noise measured before the blur (the estimator assumes white noise), then scaled by the
    # blur's white-noise gain (the L2 norm of its kernel) for the blurred cells compared below.
    sigma = noise_sigma(img8)
    if p.blur_sigma_px > 0:
        img8 = cv2.GaussianBlur(img8, (0, 0), p.blur_sigma_px)
        k1 = cv2.getGaussianKernel(2 * int(np.ceil(3 * p.blur_sigma_px)) + 1, p.blur_sigma_px)
        sigma *= float(np.sum(k1**2))  # separable: ||k1 k1^T||_2 = ||k1||_2^2
    sigma = max(sigma, p.noise_floor)

    min_area = min_area_px(mpp, p)
    max_area = max(min_area + 1, int(np.ceil(np.pi * (p.max_diameter_m / 2 / mpp) ** 2)))
    delta = p.mser_delta or int(np.clip(round(sigma), 2, 8))
    # The two polarity passes run in two threads (OpenCV releases the GIL): MSER is most of
    # the time. Where this process may use one core only, or the image is over
    # mser_concurrent_max_px (a pass holds about 70 bytes a pixel: two at once on the default
    # scene would take a campaign worker over 600 MB), one after the other (same result).
    both = img8.size <= p.mser_concurrent_max_px
    with ThreadPoolExecutor(max_workers=min(2 if both else 1, _usable_cores())) as pool:
        f_bright = pool.submit(_mser_mask, img8, min_area, max_area, delta, p)
        f_dark = pool.submit(_mser_mask, 255 - img8, min_area, max_area, delta, p)
        bright, dark = f_bright.result(), f_dark.result()
    # A cell in both a bright and a dark region (nested regions of opposite sign can share a
    # border) counts as dark: shadows are the stronger signal.
    bright &= ~dark
    dark, bright, n_terrain, n_faint = filter_parts(img8, dark, bright, sigma, mpp, p)
    return dark, bright, sigma, n_terrain, n_faint


def filter_parts(img8: np.ndarray, dark: np.ndarray, bright: np.ndarray, sigma: float,
                 mpp: float, p: HazardParams) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Steps 2-3 on MSER's ``dark`` and ``bright`` masks (``sigma`` the noise, grey levels):
    parts trimmed to their cores, then the size, terrain and contrast filters. Returns the
    kept masks and the numbers of parts dropped as terrain and as faint."""
    dark, bright = dark.copy(), bright.copy()
    min_area = min_area_px(mpp, p)
    # Part filters, before merging so that noise specks cannot chain into large blobs:
    # - contrast against the surrounding ring, both as a z-score (standard errors of the
    #   noise) and on average (noise standard deviations: a wide region a shade off the plain
    #   passes the z-test on numbers alone);
    # - terrain: wider than max_diameter_m, or wide and sprawling (bounding-box fill below
    #   min_fill: lit or shadowed slopes of the plain under a low sun, not a compact feature).
    parts, is_dark, t = _part_table(img8, dark, bright, mpp, p)
    if p.core_sigma > 0:
        # Trim each part to its core: cells darker (dark parts) or brighter (bright parts)
        # than the part's surrounding ring by core_sigma noise deviations. MSER's outermost
        # region of a nest creeps into the plain around a shadow; the trimmed-off cells are
        # plain, and the margin below grows the hazard back by a size-proportional amount.
        # On the part cells only (a tenth of the image): no image-sized float64 temporaries.
        flat = np.flatnonzero(parts)
        pl = parts.ravel()[flat]
        diff = t["ring_mean"][pl] - img8.ravel()[flat].astype(np.float64)
        core = np.zeros(img8.shape, bool)
        core.ravel()[flat] = np.where(is_dark[pl], diff, -diff) >= p.core_sigma * sigma
        del flat, pl, diff
        dark &= core
        bright &= core
        parts, is_dark, t = _part_table(img8, dark, bright, mpp, p)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = t["contrast"] / (sigma * np.sqrt(1.0 / t["area"] + 1.0 / t["ring_n"]))
    present = t["area"] >= min_area  # trimmed cores below the minimum size are dropped
    # A part over half the image is the plain itself (brighter than the dark features in it).
    too_big = present & ((t["diam_m"] > p.max_diameter_m) | (t["area"] > 0.5 * img8.size)
                         | ((t["diam_m"] > p.sprawl_min_diameter_m) & (t["fill"] < p.min_fill)))
    faint = present & ~too_big & ~((t["ring_n"] > 0) & (z >= p.min_contrast_z)
                                    & (t["contrast"] >= p.min_contrast_sigma * sigma))
    ok = present & ~too_big & ~faint
    keep_cell = ok[parts]
    return dark & keep_cell, bright & keep_cell, int(too_big.sum()), int(faint.sum())


def _usable_cores() -> int:
    """Cores this process may run on (its CPU affinity where the OS tells it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # no affinity API (macOS, Windows)
        return max(1, os.cpu_count() or 1)


def min_area_px(mpp: float, p: HazardParams) -> int:
    return max(p.min_area_px,
               int(np.floor(p.min_area_frac * np.pi * (p.min_diameter_m / 2 / mpp) ** 2)))

