"""Hazard detection in an orbital image with MSER (Lavin, Sec. II-A), and its scoring.

Craters, rocks and mounds of ``min_diameter_m`` (2 m) and more are obstacles; features wider
than ``max_diameter_m`` are terrain (a plain, a canyon, the pit itself) and are not. Under a low
sun a crater is a dark shadow on its sun-side inner wall beside a bright sunlit far wall; a rock
or mound is a bright sun-facing side with a dark cast shadow behind it; a fresh crater also has a
bright ejecta halo, the main sign of a small one under a high sun. So both polarities are
detected: MSER on the image (bright regions) and on its inverse (dark regions).

Steps: (1) MSER, both polarities; the union of each polarity's regions split into connected
*parts*. (2) Each part is trimmed to its *core*, the cells that differ from the ring of cells
just outside it by ``core_sigma`` noise deviations (MSER's outermost region of a nest creeps
into the plain around a shadow). (3) A part is kept when it is at least the minimum size, not
terrain-sized or sprawling, and differs from its ring by ``min_contrast_z`` standard errors and
``min_contrast_sigma`` deviations of the image noise (estimated from the image). (4) Dark parts
grow by ``margin_frac`` of their radius (a shadow is only part of its crater), bright parts by
one cell. (5) Hazards are the 8-connected components of the result, so a crater's shadow and
lit wall are one hazard and the region list agrees with the occupancy grid ``W``.

Input levels: MSER works on 8 bits. 8-bit images are used as they are; 16-bit (and float)
images are mapped linearly from their 0.5 and 99.5 percentiles (``stretch_percentiles``,
robust to hot and dead pixels) onto 0..255, compressing only (see :func:`to_uint8`).

Everything is array work (OpenCV MSER, connected components, distance transform, bincount);
the only Python loop over regions builds the result list.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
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
    # MSER minimum area: this fraction of the smallest obstacle's disc (a crater's shadow is
    # only part of it), and at least min_area_px pixels.
    min_area_frac: float = 0.5
    min_area_px: int = 1
    # MSER stability step, grey levels of the 8-bit image; None = the noise sigma (rounded,
    # 2..8). A fixed 4 held best on rendered and real images (whose texture the white-noise
    # estimate underrates); use a smaller step for 8-bit images of very low contrast.
    mser_delta: int | None = 4
    mser_max_variation: float = 0.25
    mser_min_diversity: float = 0.2
    # Gaussian pre-smoothing, pixels (0 = none). OpenCV's MSER takes only strict local
    # minima of its stability measure, so a blob whose edge jumps straight from its level to
    # the plain's with no intermediate levels (a drawn, not imaged, feature) can be missed;
    # a blur of ~0.7 px restores the ramp a real camera's point-spread function gives. It
    # also washes out 2-3 px features, so it is off by default for real and rendered images.
    blur_sigma_px: float = 0.0
    stretch_percentiles: tuple[float, float] = (0.5, 99.5)
    margin_frac: float = 0.5  # grow each dark part by this fraction of its radius...
    min_margin_px: int = 1  # ...and at least this many pixels
    max_margin_m: float = 10.0  # ...and at most this
    # A hazard must differ from the ring around it by this many standard errors of the
    # image noise (estimated from the image; floor noise_floor grey levels): rejects the
    # stable-looking specks MSER finds in pure noise.
    min_contrast_z: float = 6.0
    # ...and by this many noise standard deviations on average: a wide region a shade off
    # the plain (albedo, gentle slopes) passes the z-test on numbers alone.
    min_contrast_sigma: float = 5.0
    core_sigma: float = 3.0  # trim parts to cells this far (noise sigmas) from their ring
    # Parts wider than sprawl_min_diameter_m filling less than min_fill of their bounding
    # box are terrain (lit or shadowed slopes under a low sun), not hazards.
    sprawl_min_diameter_m: float = 10.0
    min_fill: float = 0.25
    noise_floor: float = 1.0  # one grey level: the quantisation of a noiseless image
    ring_px: int = 2
    rock_max_diameter_m: float = 6.0  # a raised feature up to this size is a rock, else a mound
    # Direction of the sun, degrees clockwise from image up (north); None = estimate it from
    # the dark->bright offsets of the paired hazards, assuming most of them are craters.
    sun_azimuth_deg: float | None = None

    def validate(self) -> None:
        if not 0 < self.min_diameter_m < self.max_diameter_m:
            raise InputError(f"hazard sizes must satisfy 0 < min < max diameter, got "
                             f"{self.min_diameter_m} m, {self.max_diameter_m} m")
        if (self.mser_delta is not None and self.mser_delta < 1) or self.min_area_px < 1:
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
    noise_sigma: float  # image noise used by the contrast tests, grey levels (8-bit)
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
    """8-bit version of ``image`` for MSER.

    uint8 is used as it is. Other integer types (uint16) and floats are mapped linearly from
    their ``percentiles`` (robust to hot or dead pixels) onto 0..255. Integer data is only
    ever compressed, never expanded: spreading fewer than 256 used levels over 0..255 leaves
    empty grey levels between them, and MSER's stability measure (region growth over
    ``delta`` levels) then sees every region as stable. A flat image maps to mid-grey.
    """
    img = np.asarray(image)
    if img.dtype == np.uint8:
        return img
    integer = np.issubdtype(img.dtype, np.integer)
    finite = img if integer else img[np.isfinite(img)]
    if finite.size == 0:
        raise InputError("image has no finite pixel values")
    lo, hi = (float(v) for v in np.percentile(finite, percentiles))
    if hi <= lo:  # over 99 % of the image one value: use the full range instead
        lo, hi = float(finite.min()), float(finite.max())
    if hi <= lo:
        return np.full(img.shape, 128, np.uint8)
    gain = 255.0 / (hi - lo)
    if integer:
        # The spacing of the levels actually used (8-bit data saved as 16-bit is spaced by
        # 257, say): never map one level step onto more than one grey level.
        sub = finite.ravel()[:: max(1, finite.size // 1_000_000)]
        used = np.unique(sub[(sub >= lo) & (sub <= hi)])
        step = float(np.median(np.diff(used))) if len(used) > 1 else 1.0
        if gain * step > 1.0:
            gain = 1.0 / step
            lo = max(lo - (255.0 / gain - (hi - lo)) / 2.0, float(finite.min()))  # centred
    scaled = (img.astype(np.float32) - np.float32(lo)) * np.float32(gain)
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
        # Rayleigh test of uniformity: n R^2 >= 6 rejects "no preferred direction" at
        # p ~ exp(-6) = 0.25 %.
        if len(u) * float(mean @ mean) >= 6.0:
            s = -mean / np.linalg.norm(mean)
            az = float(np.rad2deg(np.arctan2(s[0], -s[1])) % 360.0)
    if az is not None and paired.any():
        along = offset[paired] @ _sun_vector(az)
        raised = np.where(diam_m[paired] <= p.rock_max_diameter_m, "rock", "mound")
        kinds[paired] = np.where(along < 0, "crater", raised)
    return kinds, az


def _part_table(img8: np.ndarray, dark: np.ndarray, bright: np.ndarray, mpp: float,
                p: HazardParams) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Connected parts of each polarity on one label image (dark parts first) and their
    statistics: area, contrast against the ring just outside, bounding-box fill."""
    nd, dlab, dstat, _ = cv2.connectedComponentsWithStats(dark.astype(np.uint8), connectivity=8,
                                                          ltype=cv2.CV_32S)
    nb, blab, bstat, _ = cv2.connectedComponentsWithStats(bright.astype(np.uint8),
                                                          connectivity=8, ltype=cv2.CV_32S)
    parts = np.where(dark, dlab, np.where(bright, blab + (nd - 1), 0)).astype(np.int32)
    n = nd + nb - 1  # labels 0 (none), 1..nd-1 dark, nd..n-1 bright
    stats = np.concatenate([dstat, bstat[1:]], axis=0)
    is_dark = np.arange(n) < nd
    area = stats[:, cv2.CC_STAT_AREA].astype(np.float64)
    area[0] = 0.0
    pr, pc = np.nonzero(parts)
    pl = parts[pr, pc]
    mean_in = (np.bincount(pl, weights=img8[pr, pc].astype(np.float64), minlength=n)
               / np.maximum(area, 1))
    # Ring: cells within ring_px of a part and in no part.
    ring = cv2.dilate(parts.astype(np.float32), _disc(p.ring_px)).astype(np.int32)
    ring[parts > 0] = 0
    sel = ring > 0
    rl = ring[sel]
    ring_n = np.bincount(rl, minlength=n).astype(np.float64)
    ring_mean = (np.bincount(rl, weights=img8[sel].astype(np.float64), minlength=n)
                 / np.maximum(ring_n, 1))
    contrast = np.where(is_dark, ring_mean - mean_in, mean_in - ring_mean)
    box = (stats[:, cv2.CC_STAT_WIDTH] * stats[:, cv2.CC_STAT_HEIGHT]).astype(np.float64)
    table = {"area": area, "is_dark": is_dark, "contrast": contrast, "ring_n": ring_n,
             "ring_mean": ring_mean,
             "fill": area / np.maximum(box, 1), "diam_m": 2.0 * np.sqrt(area / np.pi) * mpp}
    return parts, is_dark, table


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
    # Noise measured before the blur (the estimator assumes white noise), then scaled by the
    # blur's white-noise gain (the L2 norm of its kernel) for the blurred cells compared below.
    sigma = noise_sigma(img8)
    if p.blur_sigma_px > 0:
        img8 = cv2.GaussianBlur(img8, (0, 0), p.blur_sigma_px)
        k1 = cv2.getGaussianKernel(2 * int(np.ceil(3 * p.blur_sigma_px)) + 1, p.blur_sigma_px)
        sigma *= float(np.sum(k1**2))  # separable: ||k1 k1^T||_2 = ||k1||_2^2
    sigma = max(sigma, p.noise_floor)

    min_area = max(p.min_area_px,
                   int(np.floor(p.min_area_frac * np.pi * (p.min_diameter_m / 2 / mpp) ** 2)))
    max_area = max(min_area + 1, int(np.ceil(np.pi * (p.max_diameter_m / 2 / mpp) ** 2)))
    delta = p.mser_delta or int(np.clip(round(sigma), 2, 8))
    # The two polarity passes run in two threads (OpenCV releases the GIL): MSER is most of
    # the time.
    with ThreadPoolExecutor(max_workers=2) as pool:
        f_bright = pool.submit(_mser_mask, img8, min_area, max_area, delta, p)
        f_dark = pool.submit(_mser_mask, 255 - img8, min_area, max_area, delta, p)
        bright, dark = f_bright.result(), f_dark.result()
    # A cell in both a bright and a dark region (nested regions of opposite sign can share a
    # border) counts as dark: shadows are the stronger signal.
    bright &= ~dark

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
        ring_mean = t["ring_mean"][parts]
        cell = img8.astype(np.float64)
        core = np.where(is_dark[parts], ring_mean - cell, cell - ring_mean) >= p.core_sigma * sigma
        core &= parts > 0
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
    dark &= keep_cell
    bright &= keep_cell

    # Grow each part by a margin: a dark part (a shadow covers only part of its crater, and a
    # cast shadow lies beside its rock) by margin_frac of its radius; a bright part (a lit
    # wall or slope, a bright ejecta halo, a rock top) shows its extent and gets the minimum.
    # One distance transform: every free cell learns its nearest kept part cell and joins
    # the occupancy when within that part's margin.
    t_diam_px = t["diam_m"] / mpp
    margin_px = np.where(is_dark, np.clip(p.margin_frac * t_diam_px / 2.0, p.min_margin_px,
                                          max(float(p.min_margin_px), p.max_margin_m / mpp)),
                         float(p.min_margin_px))
    kept_parts = np.where(ok[parts], parts, 0)
    occupancy = kept_parts > 0
    if occupancy.any():
        src = np.where(occupancy, 0, 255).astype(np.uint8)
        dist, near = cv2.distanceTransformWithLabels(src, cv2.DIST_L2, 5,
                                                     labelType=cv2.DIST_LABEL_PIXEL)
        zr, zc = np.nonzero(occupancy)  # label j is the j-th zero cell of src, raster order
        owner = np.concatenate([[0], kept_parts[zr, zc]]).astype(np.int32)[near]
        occupancy |= dist <= margin_px[owner] + 1e-6

    # Hazards: 8-connected components of the occupancy (so the region list and W agree, and
    # a crater's shadow and lit wall, joined by their margins, are one hazard).
    k, labels = cv2.connectedComponents(occupancy.astype(np.uint8), connectivity=8,
                                        ltype=cv2.CV_32S)
    k -= 1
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

    # Region pixel lists from the labels, split in one argsort.
    rr, cc = np.nonzero(labels)
    ll = labels[rr, cc]
    order = np.argsort(ll, kind="stable")
    final_area = np.bincount(ll, minlength=k + 1)
    splits = np.cumsum(final_area)[:-1]
    pix = (np.split(np.stack([cc[order], rr[order]], axis=1).astype(np.int32), splits[1:])
           if k else [])
    final_diam_m = 2.0 * np.sqrt(final_area[1:] / np.pi) * mpp
    k_dark, k_bright = dark_area > 0, bright_area > 0
    # Kind from the size as detected (before the margin): rock versus mound.
    kinds, az = _classify(offset, k_dark & k_bright, k_dark, detected_diam_m, p)
    centres = np.stack([np.bincount(ll, weights=cc, minlength=k + 1)[1:],
                        np.bincount(ll, weights=rr, minlength=k + 1)[1:]],
                       axis=1).astype(np.float64)
    centres /= np.maximum(final_area[1:], 1)[:, None]
    regions = [HazardRegion(
        pixels=pts, center_px=(float(centres[i, 0]), float(centres[i, 1])),
        equivalent_diameter_m=float(final_diam_m[i]),
        polarity="dark" if dark_area[i] >= bright_area[i] else "bright",
        kind=str(kinds[i]), has_dark=bool(k_dark[i]), has_bright=bool(k_bright[i]))
        for i, pts in enumerate(pix)]
    counts = {kd: int(np.sum(kinds == kd)) for kd in KINDS}
    counts["total"] = k
    counts["terrain_dropped"] = int(too_big.sum())
    counts["low_contrast_dropped"] = int(faint.sum())
    return HazardMap(occupancy=labels > 0, labels=labels, regions=regions, mpp=mpp, params=p,
                     sun_azimuth_deg=az, noise_sigma=sigma, counts=counts)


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
