"""Steps 5-6 of detection: margins, connected hazards, kinds and the sun azimuth estimate;
the ``HazardRegion`` and ``HazardMap`` results (see ``planner.orbital.hazards``)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import cv2
import numpy as np

from planner.core.errors import InputError
from planner.core.illumination import direction_px
from planner.orbital.hazards.params import KINDS, HazardParams
from planner.orbital.sun import SunEstimate


@dataclass(frozen=True)
class HazardRegion:
    """One detected hazard. ``pixels`` are ``(k, 2)`` int32 ``(col, row)`` of its cells."""

    pixels: np.ndarray
    center_px: tuple[float, float]
    equivalent_diameter_m: float
    polarity: str  # 'dark' or 'bright': the part with more pixels before growing ('unknown':
    # a region of a given mask)
    kind: str  # one of KINDS
    has_dark: bool
    has_bright: bool

    def outline_px(self) -> np.ndarray:
        """Outer boundary ``(n, 2)`` int ``(col, row)`` of the region (OpenCV contour)."""
        c0, r0 = self.pixels.min(axis=0)
        c1, r1 = self.pixels.max(axis=0)
        crop = np.zeros((r1 - r0 + 1, c1 - c0 + 1), np.uint8)
        crop[self.pixels[:, 1] - r0, self.pixels[:, 0] - c0] = 1
        contours, _ = cv2.findContours(crop, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        best = max(contours, key=cv2.contourArea)
        return best.reshape(-1, 2).astype(np.int64) + np.array([c0, r0])


@dataclass(frozen=True)
class HazardMap:
    """Result of ``detect_hazards`` (or ``hazard_map_from_mask``).

    ``occupancy`` is the workspace ``W`` (True = obstacle), ``labels`` the same cells numbered
    ``i + 1`` for ``regions[i]`` (0 = free). ``params`` are the detection settings, None for a
    map given as a mask.
    """

    occupancy: np.ndarray
    labels: np.ndarray
    regions: list[HazardRegion]
    mpp: float
    params: HazardParams | None
    sun_azimuth_deg: float | None  # the given or estimated sun direction (None: unknown)
    noise_sigma: float  # image noise used by the contrast tests, grey levels (8-bit)
    counts: dict[str, int] = field(default_factory=dict)
    sun_elevation_deg: float | None = None  # the given or estimated sun elevation (None: unknown)
    sun: SunEstimate | None = None  # both angles and where they came from (None: a mask)

    def params_dict(self) -> dict:
        return {} if self.params is None else asdict(self.params)


def estimate_azimuth(offset: np.ndarray) -> float | None:
    """Sun azimuth (deg clockwise from north) from dark->bright offsets ``(n, 2)`` (col, row)
    of paired features, or None when they show no preferred direction.

    Craters outnumber raised features of the same size on planetary plains, so the mean
    dark->bright direction points away from the sun.
    """
    if len(offset) < 3:
        return None
    u = offset / np.maximum(np.linalg.norm(offset, axis=1, keepdims=True), 1e-9)
    mean = u.mean(axis=0)
    # Rayleigh test of uniformity: n R^2 >= 3 rejects "no preferred direction" at
    # p ~ exp(-3) = 5 %.
    if len(u) * float(mean @ mean) < 3.0:
        return None
    s = -mean / np.linalg.norm(mean)
    return float(np.rad2deg(np.arctan2(s[0], -s[1])) % 360.0)


def classify(offset: np.ndarray, paired: np.ndarray, has_dark: np.ndarray,
              diam_m: np.ndarray, p: HazardParams,
              az: float | None = None) -> tuple[np.ndarray, float | None]:
    """Kind per hazard from where its bright part lies relative to its dark part.

    A crater's shadow falls on its sun-side wall, so its lit wall is away from the sun; a
    raised rock or mound is lit on the sun side and casts its shadow away from the sun.
    ``offset`` is bright centroid minus dark centroid (pixels).
    """
    kinds = np.full(len(offset), "unknown", dtype=object)
    kinds[has_dark & ~paired] = "crater"  # a lone dark blob: a shadow-filled bowl
    if az is None:
        az = p.sun_azimuth_deg if p.sun_azimuth_deg is not None else estimate_azimuth(
            offset[paired])
    if az is not None and paired.any():
        along = offset[paired] @ direction_px(az)
        raised = np.where(diam_m[paired] <= p.rock_max_diameter_m, "rock", "mound")
        kinds[paired] = np.where(along < 0, "crater", raised)
    return kinds, az


def pair_offsets(dark: np.ndarray, bright: np.ndarray) -> np.ndarray:
    """Bright-minus-dark centroid offsets ``(n, 2)`` (col, row) of the features (parts within a
    pixel of each other) that have both polarities."""
    k, foot = cv2.connectedComponents(cv2.dilate((dark | bright).astype(np.uint8),
                                                 np.ones((3, 3), np.uint8)),
                                      connectivity=8, ltype=cv2.CV_32S)
    cen = []
    for mask in (dark, bright):
        r, c = np.nonzero(mask)
        lab = foot[r, c]
        w = np.bincount(lab, minlength=k).astype(np.float64)
        cen.append((np.stack([np.bincount(lab, weights=c, minlength=k),
                              np.bincount(lab, weights=r, minlength=k)], 1)
                    / np.maximum(w, 1)[:, None], w))
    (cd, wd), (cb, wb) = cen
    both = (wd > 0) & (wb > 0)
    both[0] = False
    return (cb - cd)[both]


def grow_and_label(dark: np.ndarray, bright: np.ndarray, mpp: float, p: HazardParams,
                   sigma: float, extra_counts: dict[str, int],
                   sun: SunEstimate | None = None) -> HazardMap:
    """Steps 5-6: margins, connected hazards, kinds; the :class:`HazardMap`."""
    # Grow each part by a margin: a dark part (a shadow covers only part of its crater, and a
    # cast shadow lies beside its rock) by margin_frac of its radius; a bright part (a lit
    # wall or slope, a bright ejecta halo, a rock top) shows its extent and gets the minimum.
    # One distance transform: every free cell learns its nearest kept part cell and joins
    # the occupancy when within that part's margin.
    _, dlab, dstat, _ = cv2.connectedComponentsWithStats(dark.astype(np.uint8), connectivity=8,
                                                          ltype=cv2.CV_32S)
    d_diam_px = 2.0 * np.sqrt(dstat[:, cv2.CC_STAT_AREA] / np.pi)
    margin_dark = np.clip(p.margin_frac * d_diam_px / 2.0, p.min_margin_px,
                          max(float(p.min_margin_px), p.max_margin_m / mpp))
    occupancy = dark | bright
    if occupancy.any():
        src = np.where(occupancy, 0, 255).astype(np.uint8)
        dist, near = cv2.distanceTransformWithLabels(src, cv2.DIST_L2, 5,
                                                     labelType=cv2.DIST_LABEL_PIXEL)
        zr, zc = np.nonzero(occupancy)  # label j is the j-th zero cell of src, raster order
        # Margin per source cell: its dark part's, or the minimum for bright cells.
        cell_margin = np.where(dark[zr, zc], margin_dark[dlab[zr, zc]], float(p.min_margin_px))
        margin = np.concatenate([[0.0], cell_margin])[near]
        occupancy = occupancy | (dist <= margin + 1e-6)

    # Hazards: 8-connected components of the occupancy (so the region list and W agree, and
    # a crater's shadow and lit wall, joined by their margins, are one hazard).
    labels, pix, centres, final_diam_m = label_regions(occupancy, mpp)
    k = len(pix)
    rows, cols = np.nonzero(dark | bright)
    lab = labels[rows, cols]
    cell_dark = dark[rows, cols]
    dark_area = np.bincount(lab, weights=cell_dark, minlength=k + 1)
    bright_area = np.bincount(lab, weights=~cell_dark, minlength=k + 1)

    def _centroid(sel: np.ndarray, weight: np.ndarray) -> np.ndarray:
        w = np.maximum(weight, 1e-12)
        return np.stack([np.bincount(lab[sel], weights=cols[sel], minlength=k + 1) / w,
                         np.bincount(lab[sel], weights=rows[sel], minlength=k + 1) / w],
                        axis=1)

    offset = (_centroid(~cell_dark, bright_area) - _centroid(cell_dark, dark_area))[1:]
    detected_diam_m = 2.0 * np.sqrt((dark_area + bright_area)[1:] / np.pi) * mpp
    dark_area, bright_area = dark_area[1:], bright_area[1:]

    k_dark, k_bright = dark_area > 0, bright_area > 0
    # Kind from the size as detected (before the margin): rock versus mound.
    kinds, _ = classify(offset, k_dark & k_bright, k_dark, detected_diam_m, p,
                        None if sun is None else sun.sun_azimuth_deg)
    regions = [HazardRegion(
        pixels=pts, center_px=(float(centres[i, 0]), float(centres[i, 1])),
        equivalent_diameter_m=float(final_diam_m[i]),
        polarity="dark" if dark_area[i] >= bright_area[i] else "bright",
        kind=str(kinds[i]), has_dark=bool(k_dark[i]), has_bright=bool(k_bright[i]))
        for i, pts in enumerate(pix)]
    counts = {kd: int(np.sum(kinds == kd)) for kd in KINDS}
    counts["total"] = k
    counts.update(extra_counts)
    sun = sun or SunEstimate(None, None, "unknown", "unknown")
    return HazardMap(occupancy=labels > 0, labels=labels, regions=regions, mpp=mpp, params=p,
                     sun_azimuth_deg=sun.sun_azimuth_deg, noise_sigma=sigma, counts=counts,
                     sun_elevation_deg=sun.sun_elevation_deg, sun=sun)


def label_regions(occupancy: np.ndarray, mpp: float
                  ) -> tuple[np.ndarray, list[np.ndarray], np.ndarray, np.ndarray]:
    """The 8-connected components of ``occupancy``: ``(labels, pixels, centres_px,
    diameters_m)`` with ``labels`` int32 (``i + 1`` for region ``i``, 0 = free), ``pixels[i]``
    its ``(k, 2)`` int32 ``(col, row)`` cells in raster order, ``centres_px`` ``(n, 2)`` their
    centroids and ``diameters_m`` the diameters of discs of equal area. Array work: one
    labelling, one argsort."""
    k, labels = cv2.connectedComponents(np.asarray(occupancy).astype(np.uint8), connectivity=8,
                                        ltype=cv2.CV_32S)
    k -= 1
    rr, cc = np.nonzero(labels)
    ll = labels[rr, cc]
    order = np.argsort(ll, kind="stable")
    area = np.bincount(ll, minlength=k + 1)
    splits = np.cumsum(area)[:-1]
    pix = (np.split(np.stack([cc[order], rr[order]], axis=1).astype(np.int32), splits[1:])
           if k else [])
    centres = np.stack([np.bincount(ll, weights=cc, minlength=k + 1)[1:],
                        np.bincount(ll, weights=rr, minlength=k + 1)[1:]],
                       axis=1).astype(np.float64)
    centres /= np.maximum(area[1:], 1)[:, None]
    diam_m = 2.0 * np.sqrt(area[1:] / np.pi) * mpp
    return labels, pix, centres, diam_m


def hazard_map_from_mask(mask: np.ndarray, mpp: float, *, sun_elevation_deg: float | None = None,
                         sun_azimuth_deg: float | None = None) -> HazardMap:
    """A hazard map given as a mask (a caller's own detector, the truth): its regions are the
    8-connected components, of kind and polarity "unknown"; ``params`` is None (no detection
    settings made it) and ``noise_sigma`` NaN."""
    occ = np.asarray(mask)
    if occ.ndim != 2 or occ.dtype != bool:
        raise InputError(f"hazard mask must be a 2-D boolean array, got {occ.dtype} array of "
                         f"shape {occ.shape}")
    if not (np.isfinite(mpp) and mpp > 0):
        raise InputError(f"pixel scale mpp must be a finite number > 0 m/px, got {mpp!r}")
    labels, pix, centres, diam_m = label_regions(occ, float(mpp))
    regions = [HazardRegion(pixels=pts, center_px=(float(centres[i, 0]), float(centres[i, 1])),
                            equivalent_diameter_m=float(diam_m[i]), polarity="unknown",
                            kind="unknown", has_dark=False, has_bright=False)
               for i, pts in enumerate(pix)]
    counts = {kd: 0 for kd in KINDS}
    counts["unknown"] = counts["total"] = len(regions)
    return HazardMap(occupancy=labels > 0, labels=labels, regions=regions, mpp=float(mpp),
                     params=None, sun_azimuth_deg=sun_azimuth_deg, noise_sigma=float("nan"),
                     counts=counts, sun_elevation_deg=sun_elevation_deg)
