"""The target pit: its region, outline and rim (the rover's goal sites), from the image alone.

A deep pit with near-vertical walls is a large dark, compact, shadow-filled region. Under a low
sun the shadow fills the floor; under a high sun it is a lune on the sun-side wall, the lit
floor looking like the plain around. In both cases the sun-side edge of the shadow is the rim
itself and the lune's two horns lie on the rim too: every vertex of the convex hull of the
shadow is a rim point. So the pit is taken as the circle fitted to those hull vertices, united
with the dark region and any sunlit wall touching it (bright), holes filled. When the shadow
is not arc-like (the circle fits badly) the convex hull of the region is used instead.

Candidates are dark MSER regions 30-300 m across (``PitParams``); the one chosen is the one
containing ``center_px`` when given, else the compact one nearest the image centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from planner.errors import InputError
from planner.hazards import check_image, to_uint8


@dataclass(frozen=True)
class PitParams:
    """Pit search settings; sizes in metres."""

    min_diameter_m: float = 30.0
    max_diameter_m: float = 300.0
    min_compactness: float = 0.25  # 4 pi A / P^2 of the filled dark region (disc = 1)
    blur_sigma_m: float = 1.5  # smooth away small-scale texture before the search
    mser_delta: int = 6
    max_circle_rms: float = 0.12  # circle-fit residual / radius above which the hull is used
    max_center_offset_frac: float = 0.75  # a given centre may lie this far (x radius) outside

    def validate(self) -> None:
        if not 0 < self.min_diameter_m < self.max_diameter_m:
            raise InputError(f"pit sizes must satisfy 0 < min < max diameter, got "
                             f"{self.min_diameter_m} m, {self.max_diameter_m} m")


@dataclass(frozen=True)
class Pit:
    """The target pit. Pixel coordinates are ``(col, row)``."""

    mask: np.ndarray  # bool (rows, cols): the pit, an obstacle for W
    outline_px: np.ndarray  # (n, 2) int: outer boundary of the mask (closed polygon)
    rim_px: np.ndarray  # (m, 2) int: cells just outside the mask, 8-adjacent to it
    center_px: tuple[float, float]  # centroid of the mask
    equivalent_diameter_m: float  # diameter of the disc of equal area
    method: str  # 'circle' (fitted to the shadow's hull) or 'hull'


def _fill_holes(mask: np.ndarray) -> np.ndarray:
    return ndimage.binary_fill_holes(mask)


def _fit_circle(pts: np.ndarray) -> tuple[float, float, float, float]:
    """Algebraic (Kasa) least-squares circle through ``pts`` (n, 2): cx, cy, r, rms/r."""
    x, y = pts[:, 0].astype(np.float64), pts[:, 1].astype(np.float64)
    a = np.stack([x, y, np.ones_like(x)], axis=1)
    b = x * x + y * y
    (c0, c1, c2), *_ = np.linalg.lstsq(a, b, rcond=None)
    cx, cy = c0 / 2.0, c1 / 2.0
    r = float(np.sqrt(max(c2 + cx * cx + cy * cy, 0.0)))
    rms = float(np.sqrt(np.mean((np.hypot(x - cx, y - cy) - r) ** 2))) / max(r, 1e-9)
    return float(cx), float(cy), r, rms


def _candidates(img8: np.ndarray, mpp: float, p: PitParams) -> list[np.ndarray]:
    """Filled masks (cropped coordinates are not worth it: candidates are few) of large dark
    MSER regions within the size bounds."""
    min_area = int(np.pi * (p.min_diameter_m / 2 / mpp) ** 2 * 0.5)  # lune: half a disc
    max_area = int(np.pi * (p.max_diameter_m / 2 / mpp) ** 2)
    mser = cv2.MSER_create(delta=p.mser_delta, min_area=max(min_area, 5),
                           max_area=max(max_area, min_area + 10), max_variation=0.5)
    mser.setPass2Only(True)  # bright pass only; on the inverse image = dark regions
    regions, boxes = mser.detectRegions(255 - img8)
    return list(zip(regions, boxes, strict=True))


def _region_mask(pts: np.ndarray, box: np.ndarray, shape: tuple[int, int],
                 pad: int) -> tuple[np.ndarray, int, int]:
    """Mask of an MSER point set in a padded crop; returns (mask, col0, row0)."""
    x0, y0 = max(int(box[0]) - pad, 0), max(int(box[1]) - pad, 0)
    x1 = min(int(box[0] + box[2]) + pad, shape[1])
    y1 = min(int(box[1] + box[3]) + pad, shape[0])
    m = np.zeros((y1 - y0, x1 - x0), bool)
    m[pts[:, 1] - y0, pts[:, 0] - x0] = True
    return m, x0, y0


def _compactness(mask: np.ndarray) -> float:
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    if not contours:
        return 0.0
    c = max(contours, key=cv2.contourArea)
    perim = cv2.arcLength(c, True)
    return float(4 * np.pi * mask.sum() / perim**2) if perim > 0 else 0.0


def _complete(dark: np.ndarray, img8: np.ndarray, p: PitParams) -> tuple[np.ndarray, str]:
    """Whole-pit mask (same crop as ``dark``) from its dark region: see the module docstring."""
    region = _fill_holes(dark)
    # A sunlit wall touching the shadow is part of the pit: bright pixels (above the crop's
    # 90th percentile) connected to the region within a thin band around it.
    band = cv2.dilate(region.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    bright = img8 >= np.percentile(img8, 90)
    lab, _ = ndimage.label(bright)
    touch = np.unique(lab[band & bright])
    touch = touch[touch > 0]
    if len(touch):
        wall = np.isin(lab, touch)
        # Only walls no larger than the shadow: a bright plain is not a wall.
        if wall.sum() <= region.sum():
            region = _fill_holes(region | wall)
    contours, _ = cv2.findContours(region.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    c = max(contours, key=cv2.contourArea).reshape(-1, 2)
    hull = cv2.convexHull(c.astype(np.int32)).reshape(-1, 2)
    out = np.zeros(region.shape, np.uint8)
    method = "hull"
    if len(hull) >= 5:
        # Hull vertices are sparse along straight runs: fit on the hull outline sampled
        # evenly would weight the chord; the vertices alone lie on the rim.
        cx, cy, r, rms = _fit_circle(hull)
        fill_ratio = region.sum() / (np.pi * r * r) if r > 0 else 1.0
        if rms <= p.max_circle_rms and fill_ratio < 0.9:
            cv2.circle(out, (round(cx), round(cy)), round(r), 1, -1)
            method = "circle"
    if method == "hull":
        cv2.fillPoly(out, [hull.astype(np.int32)], 1)
    return _fill_holes((out > 0) | region), method


def find_pit(image: np.ndarray, mpp: float, center_px: tuple[float, float] | None = None,
             params: PitParams | None = None) -> Pit:
    """Find the target pit in ``image`` (``mpp`` metres per pixel).

    With ``center_px`` (col, row) the pit is the candidate containing it (or nearest to it
    within ``max_center_offset_frac`` of its radius); without, the compact candidate nearest
    the image centre. Raises ``InputError`` when none is found.
    """
    p = params or PitParams()
    p.validate()
    img = check_image(image, mpp)
    mpp = float(mpp)
    rows, cols = img.shape
    if center_px is not None:
        cx, cy = float(center_px[0]), float(center_px[1])
        if not (np.isfinite(cx) and np.isfinite(cy) and -0.5 <= cx < cols - 0.5
                and -0.5 <= cy < rows - 0.5):
            raise InputError(f"pit centre ({cx:g}, {cy:g}) px is outside the {cols} x {rows} "
                             f"image; give --pit-center COL,ROW inside it")
    img8 = to_uint8(img)
    if p.blur_sigma_m / mpp >= 0.5:
        img8 = cv2.GaussianBlur(img8, (0, 0), p.blur_sigma_m / mpp)

    target = np.array([(cols - 1) / 2.0, (rows - 1) / 2.0] if center_px is None
                      else [cx, cy])
    best = None  # (score, region data)
    pad = max(3, int(0.1 * p.max_diameter_m / mpp))
    for pts, box in _candidates(img8, mpp, p):
        centroid = pts.mean(axis=0)
        dist = float(np.hypot(*(centroid - target)))
        radius_px = np.sqrt(len(pts) / np.pi)
        # MSER returns nested regions; a quick distance cut avoids completing far ones.
        if center_px is not None and dist > 3 * radius_px + 2:
            continue
        m, x0, y0 = _region_mask(pts, box, img8.shape, pad)
        if _compactness(_fill_holes(m)) < p.min_compactness:
            continue
        full, method = _complete(m, img8[y0:y0 + m.shape[0], x0:x0 + m.shape[1]], p)
        d_m = 2.0 * np.sqrt(full.sum() / np.pi) * mpp
        if not p.min_diameter_m <= d_m <= p.max_diameter_m * 1.2:
            continue
        if center_px is not None:
            tc, tr = round(cx) - x0, round(cy) - y0
            inside = 0 <= tr < full.shape[0] and 0 <= tc < full.shape[1] and full[tr, tc]
            r_px = d_m / 2 / mpp
            fr, fc = np.nonzero(full)
            gap = 0.0 if inside else float(np.min(np.hypot(fc - tc, fr - tr)))
            if gap > p.max_center_offset_frac * r_px:
                continue
            # Containing regions first; among them the largest (the whole pit, not a
            # nested part of its shadow).
            score = (gap, -d_m)
        else:
            score = (dist, -d_m)
        if best is None or score < best[0]:
            best = (score, full, x0, y0, method)
    if best is None:
        if center_px is None:
            raise InputError("no pit found near the image centre (no dark compact region "
                             f"{p.min_diameter_m:g}-{p.max_diameter_m:g} m across); give "
                             "--pit-center COL,ROW")
        raise InputError(f"no pit found at ({cx:g}, {cy:g}) px (no dark compact region "
                         f"{p.min_diameter_m:g}-{p.max_diameter_m:g} m across there); check "
                         "--pit-center COL,ROW or --mpp")
    _, full, x0, y0, method = best
    mask = np.zeros(img.shape, bool)
    mask[y0:y0 + full.shape[0], x0:x0 + full.shape[1]] = full
    return pit_from_mask(mask, mpp, method)


def pit_from_mask(mask: np.ndarray, mpp: float, method: str = "mask") -> Pit:
    """Outline, rim and size of a given pit mask (True = pit)."""
    m = np.asarray(mask, dtype=bool)
    if m.ndim != 2 or not m.any():
        raise InputError("pit mask must be a non-empty 2-D boolean array")
    # Rim = cells 8-adjacent to the pit but outside it: a closed 8-connected ring.
    ring = cv2.dilate(m.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & ~m
    rr, rc = np.nonzero(ring)
    contours, _ = cv2.findContours(m.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    outline = max(contours, key=cv2.contourArea).reshape(-1, 2).astype(np.int64)
    pr, pc = np.nonzero(m)
    return Pit(mask=m, outline_px=outline, rim_px=np.stack([rc, rr], axis=1).astype(np.int64),
               center_px=(float(pc.mean()), float(pr.mean())),
               equivalent_diameter_m=float(2.0 * np.sqrt(m.sum() / np.pi) * mpp),
               method=method)
