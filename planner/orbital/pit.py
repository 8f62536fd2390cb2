"""The target pit: its region, outline and rim (the rover's goal sites), from the image alone.

A deep pit with near-vertical walls is a large dark, compact, shadow-filled region. Under a low
sun the shadow fills the floor; under a high sun it is a lune on the sun-side wall, the lit
floor looking like the plain around. In both cases the sun-side edge of the shadow is the rim
itself: the contour cells that lie on the short edges of the shadow's convex hull (long hull
edges are chords across the lune) are rim points. So the pit is the circle fitted to them,
united with the dark region and any sunlit wall touching it, holes filled; when the shadow is
not arc-like (the circle fits badly, or the shadow already fills it) the convex hull of the
region is used instead.

Candidates: dark MSER regions within the size bounds (``PitParams``: 30-300 m across and at
least 20 pixels, so that the scale sets the smallest target), their union split into
components, each cut back to its shadow by Otsu's threshold within its crop and opened to cut
bridges to nearby shadows. The one chosen contains ``center_px`` when given, else is the
compact one nearest the image centre. A lune split in two by a ramp (a high sun on the ramp
side) is joined with its other half when together they fit one circle.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from planner.core.errors import InputError
from planner.core.raster import check_image, to_uint8
from planner.orbital.pit_params import PitParams

__all__ = ["Pit", "PitParams", "find_pit", "pit_from_mask"]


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


def _largest(mask: np.ndarray) -> np.ndarray:
    """The largest 8-connected component of ``mask``."""
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n <= 2:
        return mask.astype(bool)
    return lab == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))


def _ellipse(radius_px: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius_px + 1, 2 * radius_px + 1))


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


def _candidates(img8: np.ndarray, mpp: float, p: PitParams) -> list[tuple[np.ndarray, int, int]]:
    """Large dark regions: connected components of the union of the dark MSER regions within
    the size bounds (MSER nests regions; the union keeps the outermost extent of each).
    Returns (filled crop mask, col0, row0) per component."""
    min_area = max(5, int(np.pi * (p.min_diameter(mpp) / 2 / mpp) ** 2 * 0.5))  # a lune: half
    max_area = max(min_area + 10, int(np.pi * (p.max_diameter_m / 2 / mpp) ** 2))
    mser = cv2.MSER_create(delta=p.mser_delta, min_area=min_area, max_area=max_area,
                           max_variation=0.5)
    mser.setPass2Only(True)  # bright pass only; on the inverse image = dark regions
    regions, _ = mser.detectRegions(255 - img8)
    union = np.zeros(img8.shape, np.uint8)
    if len(regions):
        pts = np.concatenate(regions, axis=0)
        union[pts[:, 1], pts[:, 0]] = 1
    _, lab, stats, _ = cv2.connectedComponentsWithStats(union, connectivity=8)
    pad = max(3, int(0.15 * p.max_diameter_m / mpp))
    out = []
    for i in np.flatnonzero(stats[:, cv2.CC_STAT_AREA] >= min_area):
        if i == 0:
            continue
        x, y, w, h = stats[i, :4]
        x0, y0 = max(int(x) - pad, 0), max(int(y) - pad, 0)
        x1, y1 = min(int(x + w) + pad, img8.shape[1]), min(int(y + h) + pad, img8.shape[0])
        # MSER's outermost region of a nest can creep into the plain's noise; the shadow's
        # edge is where Otsu's threshold splits the crop into shadow and plain.
        crop = img8[y0:y1, x0:x1]
        core = lab[y0:y1, x0:x1] == i
        t, _ = cv2.threshold(crop, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        dark = (crop <= t) & core
        if dark.any():
            dl, _ = ndimage.label(dark)
            biggest = np.bincount(dl[dl > 0]).argmax()
            out.append((_fill_holes(dl == biggest), x0, y0))
    return out


def _solidity(mask: np.ndarray) -> float:
    """Area / convex-hull area of a mask (1 for a convex region, ~0.3-0.6 for a lune)."""
    rr, cc = np.nonzero(mask)
    hull = cv2.convexHull(np.stack([cc, rr], axis=1).astype(np.int32))
    return float(len(rr) / max(cv2.contourArea(hull), 1.0))


def _compactness(mask: np.ndarray) -> float:
    """4 pi area / perimeter^2 of the largest outer contour (1 for a disc)."""
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    if not contours:
        return 0.0
    c = max(contours, key=cv2.contourArea)
    perim = cv2.arcLength(c, True)
    return float(4 * np.pi * mask.sum() / perim**2) if perim > 0 else 0.0


def _complete(dark: np.ndarray, img8: np.ndarray, p: PitParams,
              keep_pieces: bool = False) -> tuple[np.ndarray, str]:
    """Whole-pit mask (same crop as ``dark``) from its dark region: see the module docstring.
    ``keep_pieces`` keeps every piece of ``dark`` (a shadow split by a ramp), not the
    largest."""
    region = _fill_holes(dark) if keep_pieces else _largest(_fill_holes(dark))
    size_px = 2.0 * np.sqrt(region.sum() / np.pi)
    # Cut thin bridges to shadows of the plain next to the pit (a low sun): an opening at a
    # tenth of the region's size, keeping the largest piece.
    r_open = max(1, int(np.rint(p.open_frac * size_px / 2)))
    opened = cv2.morphologyEx(region.astype(np.uint8), cv2.MORPH_OPEN, _ellipse(r_open)) > 0
    if opened.any():
        region = opened if keep_pieces else _largest(opened)
    # A sunlit wall touching the shadow is part of the pit: bright cells (above the crop's
    # 90th percentile) within a band of wall_band_frac x size around the shadow and
    # connected to it. The band keeps lit slopes of the plain beyond the rim out.
    band_px = max(2, int(np.rint(p.wall_band_frac * size_px)))
    band = cv2.dilate(region.astype(np.uint8), _ellipse(band_px)) > 0
    bright = (img8 >= np.percentile(img8, 90)) & band
    lab, _ = ndimage.label(bright | region)
    keep = np.unique(lab[region])
    wall = np.isin(lab, keep[keep > 0]) & bright
    if 0 < wall.sum() <= region.sum():  # a wall, not a bright plain
        region = _fill_holes(region | wall)
    contours, _ = cv2.findContours(region.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    c = (np.concatenate([k.reshape(-1, 2) for k in contours]) if keep_pieces
         else max(contours, key=cv2.contourArea).reshape(-1, 2))
    hull = cv2.convexHull(c.astype(np.int32)).reshape(-1, 2)
    out = np.zeros(region.shape, np.uint8)
    method = "hull"
    # Rim points: contour cells on the convex hull's boundary (within 1.5 px of it). The
    # concave side of a shadow lune is spanned by a hull chord and so left out.
    # Long hull edges are chords (across a lune's concave side, or along a straight shadow
    # edge on the floor), not rim: only the short ones, which follow the arc, are kept.
    edge = np.full(region.shape, 255, np.uint8)
    ends = np.roll(hull, -1, axis=0)
    short = np.hypot(*(ends - hull).T) <= p.max_rim_edge_frac * 2.0 * np.sqrt(region.sum() / np.pi)
    for a, b in zip(hull[short], ends[short], strict=True):
        cv2.line(edge, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), 0, 1)
    d_hull = cv2.distanceTransform(edge, cv2.DIST_L2, 3)
    on_rim = c[d_hull[c[:, 1], c[:, 0]] <= 1.5]
    if len(on_rim) >= 8:
        cx, cy, r, rms = _fit_circle(on_rim)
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

    d_min = p.min_diameter(mpp)
    if d_min >= p.max_diameter_m:
        raise InputError(f"no pit can be found at {mpp:g} m/px: a pit must span "
                         f"{p.min_diameter_px:g} pixels ({d_min:g} m), over the largest "
                         f"{p.max_diameter_m:g} m (pit.max_diameter_m); use a finer image")
    target = np.array([(cols - 1) / 2.0, (rows - 1) / 2.0] if center_px is None
                      else [cx, cy])
    best = None  # (score, crop mask, col0, row0, method)
    cands = _candidates(img8, mpp, p)
    # Nearest first by crop centre, so that completion (the costly step) stops as soon as no
    # remaining candidate can come closer than the best so far.
    def _reach(c: tuple[np.ndarray, int, int]) -> tuple[float, float]:
        m, x0, y0 = c
        mid = np.array([x0 + m.shape[1] / 2.0, y0 + m.shape[0] / 2.0])
        return float(np.hypot(*(mid - target))), 0.6 * float(np.hypot(*m.shape))

    cands.sort(key=lambda c: _reach(c)[0])
    for m, x0, y0 in cands:
        d_mid, half_diag = _reach((m, x0, y0))
        if best is not None and d_mid - half_diag > best[0][0] + best[0][1]:
            break
        full, method = _complete(m, img8[y0:y0 + m.shape[0], x0:x0 + m.shape[1]], p)
        # A thin lune is not compact, but its circle fit shows it is part of a round pit.
        if method != "circle" and _compactness(m) < p.min_compactness:
            continue
        d_m = 2.0 * np.sqrt(full.sum() / np.pi) * mpp
        if not d_min <= d_m <= p.max_diameter_m * 1.2:
            continue
        fr, fc = np.nonzero(full)
        centre = np.array([fc.mean() + x0, fr.mean() + y0])
        if center_px is not None:
            # The region containing the given centre, else the nearest within reach.
            tc, tr = round(cx) - x0, round(cy) - y0
            inside = 0 <= tr < full.shape[0] and 0 <= tc < full.shape[1] and full[tr, tc]
            gap = 0.0 if inside else float(np.min(np.hypot(fc - tc, fr - tr)))
            if gap > p.max_center_offset_frac * d_m / 2 / mpp:
                continue
            score = (gap, float(np.hypot(*(centre - target))))
        else:
            score = (float(np.hypot(*(centre - target))), 0.0)
        if best is None or score < best[0]:
            best = (score, full, x0, y0, method)
    if best is None:
        if center_px is None:
            raise InputError("no pit found near the image centre (no dark compact region "
                             f"{d_min:g}-{p.max_diameter_m:g} m across); give "
                             "--pit-center COL,ROW")
        raise InputError(f"no pit found at ({cx:g}, {cy:g}) px (no dark compact region "
                         f"{d_min:g}-{p.max_diameter_m:g} m across there); check "
                         "--pit-center COL,ROW or --mpp")
    _, full, x0, y0, method = best
    mask = np.zeros(img.shape, bool)
    mask[y0:y0 + full.shape[0], x0:x0 + full.shape[1]] = full
    if method != "circle" and _solidity(mask) < 0.75:  # a lune, not a filled pit
        mask, method = _merge_pieces(mask, cands, img8, mpp, p) or (mask, method)
    return pit_from_mask(mask, mpp, method)


def _merge_pieces(mask: np.ndarray, cands: list[tuple[np.ndarray, int, int]], img8: np.ndarray,
                  mpp: float, p: PitParams) -> tuple[np.ndarray, str] | None:
    """Under a high sun the shadow of a pit with a ramp is split in two by the ramp: join the
    chosen region with nearby dark pieces of comparable size when together they fit one
    circle (the rim) well. Returns None when no such joint fits."""
    rr, cc = np.nonzero(mask)
    centre = np.array([cc.mean(), rr.mean()])
    extent = float(np.hypot(cc.max() - cc.min(), rr.max() - rr.min()))
    joint = mask.copy()
    added = 0
    for m, x0, y0 in cands:
        mr, mc = np.nonzero(m)
        if len(mr) < 0.15 * len(rr):
            continue
        piece_centre = np.array([mc.mean() + x0, mr.mean() + y0])
        if np.hypot(*(piece_centre - centre)) > 1.5 * extent:
            continue
        joint[mr + y0, mc + x0] = True
        added += 1
    if not added or joint.sum() <= mask.sum():
        return None
    jr, jc = np.nonzero(joint)
    pad = max(3, int(0.15 * p.max_diameter_m / mpp))
    r0, c0 = max(jr.min() - pad, 0), max(jc.min() - pad, 0)
    r1, c1 = min(jr.max() + pad + 1, mask.shape[0]), min(jc.max() + pad + 1, mask.shape[1])
    crop = joint[r0:r1, c0:c1]
    full, method = _complete(crop, img8[r0:r1, c0:c1], p, keep_pieces=True)
    d_m = 2.0 * np.sqrt(full.sum() / np.pi) * mpp
    if method != "circle" or d_m > p.max_diameter_m * 1.2 or d_m / mpp > 2.0 * extent:
        return None
    out = np.zeros(mask.shape, bool)
    out[r0:r1, c0:c1] = full
    return out, method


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
