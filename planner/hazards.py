"""Hazard detection in an orbital image with MSER (Lavin, Sec. II-A), and its scoring.

Craters, rocks and mounds of ``min_diameter_m`` (2 m) and more are obstacles; features wider
than ``max_diameter_m`` are terrain (a plain, a canyon, the pit itself) and are not. Under a low
sun a crater is a dark shadow on its sun-side inner wall beside a bright sunlit far wall; a rock
or mound is a bright sun-facing side with a dark cast shadow behind it. So both polarities are
detected (MSER on the image for bright regions, on its inverse for dark ones), touching dark and
bright parts are merged into one hazard, and each hazard is grown by a margin proportional to
its size because the detected parts cover only part of the feature.

Input levels: every image is first stretched to 8 bits between its ``stretch_percentiles``
(0.5 and 99.5 by default), whatever its type (uint8, uint16, float): MSER's ``delta`` is a
number of grey levels, so a fixed contrast scale makes one setting hold for dim and bright
images and for 16-bit data whose used range is a small part of 0..65535.

Everything here is array work (OpenCV MSER, painting, connected components, bincount); the
only Python loops run over distinct margin sizes and, in :func:`HazardRegion.outline_px`,
over one region.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import cv2
import numpy as np

from planner.errors import InputError

# Kinds of hazard we can tell from the shading pattern (see _classify).
KINDS = ("crater", "rock", "mound", "unknown")


@dataclass(frozen=True)
class HazardParams:
    """Detection settings; sizes in metres, converted to pixels with the image's ``mpp``."""

    min_diameter_m: float = 2.0  # smallest obstacle (paper: 2 m)
    max_diameter_m: float = 200.0  # wider features are terrain, not obstacles
    min_area_px: int = 3  # floor on the MSER minimum area: fewer pixels is noise
    mser_delta: int = 4  # grey levels; MSER stability step
    mser_max_variation: float = 0.5  # looser than OpenCV's 0.25: faint high-sun craters
    mser_min_diversity: float = 0.2
    blur_sigma_m: float = 0.0  # optional pre-smoothing (0 = none)
    stretch_percentiles: tuple[float, float] = (0.5, 99.5)
    merge_gap_m: float = 1.0  # dark and bright parts closer than this are one hazard
    margin_frac: float = 0.35  # grow each hazard by this fraction of its radius...
    min_margin_px: int = 1  # ...and at least this many pixels
    max_margin_m: float = 20.0  # ...and at most this
    rock_max_diameter_m: float = 6.0  # a raised feature up to this size is a rock, else a mound
    # Direction of the sun, degrees clockwise from image up (north); None = estimate it from
    # the dark->bright offsets of the paired hazards, assuming most of them are craters.
    sun_azimuth_deg: float | None = None

    def validate(self) -> None:
        if not 0 < self.min_diameter_m < self.max_diameter_m:
            raise InputError(f"hazard sizes must satisfy 0 < min < max diameter, got "
                             f"{self.min_diameter_m} m, {self.max_diameter_m} m")
        if self.mser_delta < 1 or self.min_area_px < 1:
            raise InputError(f"MSER delta and minimum area must be >= 1, got "
                             f"{self.mser_delta}, {self.min_area_px}")
        lo, hi = self.stretch_percentiles
        if not 0 <= lo < hi <= 100:
            raise InputError(f"stretch percentiles must satisfy 0 <= low < high <= 100, got "
                             f"{lo}, {hi}")
        if self.margin_frac < 0 or self.min_margin_px < 0 or self.max_margin_m < 0:
            raise InputError("hazard margins must be >= 0")


@dataclass(frozen=True)
class HazardRegion:
    """One detected hazard. ``pixels`` are ``(k, 2)`` int32 ``(col, row)`` of its cells."""

    pixels: np.ndarray
    center_px: tuple[float, float]
    equivalent_diameter_m: float
    polarity: str  # 'dark' or 'bright': the part with more pixels before growing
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
    """Result of :func:`detect_hazards`.

    ``occupancy`` is the workspace ``W`` (True = obstacle), ``labels`` the same cells numbered
    ``i + 1`` for ``regions[i]`` (0 = free).
    """

    occupancy: np.ndarray
    labels: np.ndarray
    regions: list[HazardRegion]
    mpp: float
    params: HazardParams
    sun_azimuth_deg: float | None  # the given or estimated sun direction (None: unknown)
    counts: dict[str, int] = field(default_factory=dict)

    def params_dict(self) -> dict:
        return asdict(self.params)


@dataclass(frozen=True)
class DetectionScore:
    """Detections matched to truth discs (see :func:`evaluate_detection`)."""

    recall: float
    precision: float
    n_truth: int  # truth hazards counted for recall
    n_truth_detected: int
    n_detected: int  # connected detected regions
    n_detected_true: int

    def __str__(self) -> str:
        return (f"recall {self.recall:.3f} ({self.n_truth_detected}/{self.n_truth}), "
                f"precision {self.precision:.3f} ({self.n_detected_true}/{self.n_detected})")


def to_uint8(image: np.ndarray, percentiles: tuple[float, float] = (0.5, 99.5)) -> np.ndarray:
    """Linear stretch of ``image`` between two of its percentiles to 0..255 (uint8).

    Robust to a few hot or dead pixels, and the same for 8- and 16-bit data. A flat image
    maps to mid-grey.
    """
    img = np.asarray(image)
    finite = img if np.issubdtype(img.dtype, np.integer) else img[np.isfinite(img)]
    if finite.size == 0:
        raise InputError("image has no finite pixel values")
    lo, hi = np.percentile(finite, percentiles)
    if hi <= lo:
        return np.full(img.shape, 128, np.uint8)
    scaled = (img.astype(np.float32) - np.float32(lo)) * np.float32(255.0 / (hi - lo))
    return np.clip(np.nan_to_num(scaled, nan=0.0), 0, 255).astype(np.uint8)


def check_image(image: np.ndarray, mpp: float, name: str = "image") -> np.ndarray:
    """Validate a 2-D image and pixel scale; return the image as an array."""
    img = np.asarray(image)
    if img.ndim != 2:
        raise InputError(f"{name} must be a 2-D grayscale array, got shape {img.shape}")
    if img.shape[0] < 3 or img.shape[1] < 3:
        raise InputError(f"{name} must be at least 3 x 3 pixels, got {img.shape}")
    if not (np.issubdtype(img.dtype, np.integer) or np.issubdtype(img.dtype, np.floating)):
        raise InputError(f"{name} must hold integer or float pixels, got {img.dtype}")
    if not (isinstance(mpp, int | float | np.floating | np.integer) and np.isfinite(mpp)
            and mpp > 0):
        raise InputError(f"pixel scale mpp must be a finite number > 0 m/px, got {mpp!r}")
    return img


def _mser_mask(img8: np.ndarray, min_area: int, max_area: int, p: HazardParams) -> np.ndarray:
    """Union of the MSER regions of ``img8`` that are brighter than their surroundings."""
    mser = cv2.MSER_create(delta=p.mser_delta, min_area=min_area, max_area=max_area,
                           max_variation=p.mser_max_variation,
                           min_diversity=p.mser_min_diversity)
    # OpenCV runs a dark pass then a bright pass (on the inverted image); pass2Only keeps the
    # bright one alone, so the caller picks the polarity by inverting the input.
    mser.setPass2Only(True)
    regions, _ = mser.detectRegions(img8)
    mask = np.zeros(img8.shape, bool)
    if len(regions):
        pts = np.concatenate(regions, axis=0)  # (n, 2) x=col, y=row
        mask[pts[:, 1], pts[:, 0]] = True
    return mask


def _disc(radius_px: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius_px + 1, 2 * radius_px + 1))


def _sun_vector(azimuth_deg: float) -> np.ndarray:
    """Unit vector toward the sun in image ``(col, row)`` axes (row grows southward)."""
    a = np.deg2rad(azimuth_deg)
    return np.array([np.sin(a), -np.cos(a)])


def _classify(offset: np.ndarray, paired: np.ndarray, has_dark: np.ndarray,
              diam_m: np.ndarray, p: HazardParams) -> tuple[np.ndarray, float | None]:
    """Kind per hazard from where its bright part lies relative to its dark part.

    A crater's shadow falls on its sun-side wall, so its lit wall is away from the sun; a
    raised rock or mound is lit on the sun side and casts its shadow away from the sun.
    ``offset`` is bright centroid minus dark centroid (pixels).
    """
    kinds = np.full(len(offset), "unknown", dtype=object)
    kinds[has_dark & ~paired] = "crater"  # a lone dark blob: a shadow-filled bowl
    az = p.sun_azimuth_deg
    if az is None and paired.sum() >= 3:
        # Craters outnumber raised features of the same size on planetary plains, so the mean
        # dark->bright direction points away from the sun.
        u = offset[paired] / np.maximum(np.linalg.norm(offset[paired], axis=1, keepdims=True),
                                        1e-9)
        mean = u.mean(axis=0)
        if np.linalg.norm(mean) > 0.2:  # a consistent direction, not noise
            s = -mean / np.linalg.norm(mean)
            az = float(np.rad2deg(np.arctan2(s[0], -s[1])) % 360.0)
    if az is not None and paired.any():
        along = offset[paired] @ _sun_vector(az)
        raised = np.where(diam_m[paired] <= p.rock_max_diameter_m, "rock", "mound")
        kinds[paired] = np.where(along < 0, "crater", raised)
    return kinds, az


def detect_hazards(image: np.ndarray, mpp: float,
                   params: HazardParams | None = None) -> HazardMap:
    """Obstacles of ``min_diameter_m`` to ``max_diameter_m`` in a grayscale orbital image.

    ``mpp`` is metres per pixel. Returns the occupancy grid ``W`` and the hazard regions.
    """
    p = params or HazardParams()
    p.validate()
    img = check_image(image, mpp)
    mpp = float(mpp)
    img8 = to_uint8(img, p.stretch_percentiles)
    if p.blur_sigma_m > 0:
        img8 = cv2.GaussianBlur(img8, (0, 0), p.blur_sigma_m / mpp)

    min_area = max(p.min_area_px, int(np.floor(np.pi * (p.min_diameter_m / 2 / mpp) ** 2)))
    max_area = max(min_area + 1, int(np.ceil(np.pi * (p.max_diameter_m / 2 / mpp) ** 2)))
    bright = _mser_mask(img8, min_area, max_area, p)
    dark = _mser_mask(255 - img8, min_area, max_area, p)
    # A pixel both in a bright and a dark region (nested regions of opposite sign can share
    # a border) counts as dark: shadows are the stronger signal.
    bright &= ~dark

    # Merge dark and bright parts that lie within merge_gap_m of each other into one hazard.
    union = (dark | bright).astype(np.uint8)
    gap_px = max(1, int(round(p.merge_gap_m / mpp)))
    joined = cv2.dilate(union, _disc((gap_px + 1) // 2))
    n, comp = cv2.connectedComponents(joined, connectivity=8, ltype=cv2.CV_32S)
    comp = np.where(union > 0, comp, 0)  # keep labels only on detected pixels

    # Per-hazard statistics by bincount (vectorised over all hazards at once).
    rows, cols = np.nonzero(comp)
    lab = comp[rows, cols]
    area = np.bincount(lab, minlength=n).astype(np.float64)
    is_dark = dark[rows, cols]
    dark_area = np.bincount(lab, weights=is_dark, minlength=n)
    bright_area = area - dark_area

    def _centroid(sel: np.ndarray, weight: np.ndarray) -> np.ndarray:
        w = np.maximum(weight, 1e-12)
        cx = np.bincount(lab[sel], weights=cols[sel], minlength=n) / w
        cy = np.bincount(lab[sel], weights=rows[sel], minlength=n) / w
        return np.stack([cx, cy], axis=1)

    offset = _centroid(~is_dark, bright_area) - _centroid(is_dark, dark_area)
    diam_px = 2.0 * np.sqrt(area / np.pi)
    keep = (area > 0) & (diam_px * mpp <= p.max_diameter_m)
    keep[0] = False

    # Grow each hazard by a size-proportional margin; hazards are grouped by their (integer)
    # margin so there is one full-image dilation per distinct margin, not one per hazard.
    margin_px = np.clip(np.rint(p.margin_frac * diam_px / 2.0), p.min_margin_px,
                        max(p.min_margin_px, int(p.max_margin_m / mpp))).astype(np.int64)
    kept_ids = np.flatnonzero(keep)
    remap = np.zeros(n, np.int32)
    remap[kept_ids] = np.arange(1, len(kept_ids) + 1, dtype=np.int32)
    base = remap[comp]
    labels = base.copy()
    for m in np.unique(margin_px[kept_ids]):
        if m <= 0:
            continue
        sel = np.zeros(len(kept_ids) + 1, bool)
        sel[remap[kept_ids[margin_px[kept_ids] == m]]] = True
        src = np.where(sel[base], base, 0).astype(np.float32)  # float: exact below 2^24
        grown = cv2.dilate(src, _disc(int(m))).astype(np.int32)
        fill = (labels == 0) & (grown > 0)
        labels[fill] = grown[fill]

    # Region pixel lists from the final labels, split in one argsort.
    rr, cc = np.nonzero(labels)
    ll = labels[rr, cc]
    order = np.argsort(ll, kind="stable")
    splits = np.cumsum(np.bincount(ll, minlength=len(kept_ids) + 1))[:-1]
    pix = np.split(np.stack([cc[order], rr[order]], axis=1).astype(np.int32), splits[1:])

    k_dark = dark_area[kept_ids] > 0
    k_bright = bright_area[kept_ids] > 0
    final_area = np.bincount(ll, minlength=len(kept_ids) + 1)[1:].astype(np.float64)
    final_diam_m = 2.0 * np.sqrt(final_area / np.pi) * mpp
    kinds, az = _classify(offset[kept_ids], k_dark & k_bright, k_dark, final_diam_m, p)

    regions = []
    for i, pts in enumerate(pix):
        c = pts.mean(axis=0)
        regions.append(HazardRegion(
            pixels=pts, center_px=(float(c[0]), float(c[1])),
            equivalent_diameter_m=float(final_diam_m[i]),
            polarity="dark" if dark_area[kept_ids[i]] >= bright_area[kept_ids[i]] else "bright",
            kind=str(kinds[i]), has_dark=bool(k_dark[i]), has_bright=bool(k_bright[i])))
    counts = {k: int(np.sum(kinds == k)) for k in KINDS}
    counts["total"] = len(regions)
    counts["terrain_dropped"] = int(np.sum((area[1:] > 0) & ~keep[1:]))
    return HazardMap(occupancy=labels > 0, labels=labels, regions=regions, mpp=mpp, params=p,
                     sun_azimuth_deg=az, counts=counts)


def evaluate_detection(occupancy: np.ndarray, truth_centres_px: np.ndarray,
                       truth_diameters_px: np.ndarray,
                       recall_mask: np.ndarray | None = None) -> DetectionScore:
    """Recall and precision of an occupancy grid against truth hazard discs.

    Matching rule: a truth hazard is *detected* when at least one occupied cell centre lies in
    its disc (centre ``(col, row)`` px, radius ``max(d / 2, 0.5)`` px, the half pixel so that a
    sub-pixel hazard can be hit by the cell that holds it). A detected region (8-connected
    component of ``occupancy``) is a *true positive* when any of its cells lies in any truth
    disc. ``recall_mask`` (bool per truth hazard) selects the hazards counted for recall, e.g.
    those of 2 m and more; all truth discs count for precision, so that finding a real but
    smaller feature is not called a false alarm.
    """
    occ = np.asarray(occupancy, dtype=bool)
    if occ.ndim != 2:
        raise InputError(f"occupancy must be 2-D, got shape {occ.shape}")
    centres = np.asarray(truth_centres_px, dtype=np.float64).reshape(-1, 2)
    diam = np.asarray(truth_diameters_px, dtype=np.float64).reshape(-1)
    if len(centres) != len(diam):
        raise InputError(f"truth centres ({len(centres)}) and diameters ({len(diam)}) differ "
                         "in number")
    sel = np.ones(len(diam), bool) if recall_mask is None else np.asarray(recall_mask, bool)
    radius = np.maximum(diam / 2.0, 0.5)
    rows, cols = occ.shape

    n_det, comp = cv2.connectedComponents(occ.astype(np.uint8), connectivity=8,
                                          ltype=cv2.CV_32S)
    n_det -= 1
    hit = np.zeros(len(diam), bool)
    true_comp = np.zeros(n_det + 1, bool)
    if n_det > 0 and len(diam):
        # Cells within each disc, all discs at once: a bounding square per disc, offsets
        # broadcast, cells outside the disc or the image discarded. Big discs are few, so
        # the offsets are built per distinct (ceil) radius.
        rad_i = np.ceil(radius).astype(np.int64)
        for r in np.unique(rad_i):
            idx = np.flatnonzero(rad_i == r)
            d = np.arange(-r, r + 1)
            dc, dr = np.meshgrid(d, d)
            cc = np.rint(centres[idx, 0])[:, None] + dc.ravel()[None, :]
            rr = np.rint(centres[idx, 1])[:, None] + dr.ravel()[None, :]
            inside = ((cc - centres[idx, 0:1]) ** 2 + (rr - centres[idx, 1:2]) ** 2
                      <= radius[idx, None] ** 2)
            inside &= (cc >= 0) & (cc < cols) & (rr >= 0) & (rr < rows)
            ci = np.where(inside, cc, 0).astype(np.int64)
            ri = np.where(inside, rr, 0).astype(np.int64)
            lab = np.where(inside, comp[ri, ci], 0)
            hit[idx] = (lab > 0).any(axis=1)
            true_comp[np.unique(lab)] = True
    true_comp[0] = False
    n_truth = int(sel.sum())
    n_hit = int((hit & sel).sum())
    n_tp = int(true_comp.sum())
    return DetectionScore(recall=n_hit / n_truth if n_truth else float("nan"),
                          precision=n_tp / n_det if n_det else float("nan"),
                          n_truth=n_truth, n_truth_detected=n_hit, n_detected=n_det,
                          n_detected_true=n_tp)
