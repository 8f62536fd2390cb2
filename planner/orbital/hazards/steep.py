"""Step 4 of detection: the steep-wall test, which keeps only the parts whose shading or
shadow says a wall too steep to drive (see ``planner.orbital.hazards``); and the per-part
measures it and the sun elevation estimate (``planner.orbital.sun``) share."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np

from planner.core.illumination import direction_px, sweep_frame
from planner.orbital.hazards.params import HazardParams
from planner.orbital.sun import max_brightness, tilt_from_brightness


def _label_quantile(lab: np.ndarray, val: np.ndarray, n: int, q: float) -> np.ndarray:
    """Per label ``0..n-1`` the ``q`` quantile (lower order statistic) of ``val``; NaN where a
    label has no cells. One lexsort, no loop over labels."""
    out = np.full(n, np.nan)
    if len(lab) == 0:
        return out
    order = np.lexsort((val, lab))
    vs = val[order]
    cnt = np.bincount(lab, minlength=n)
    start = np.concatenate([[0], np.cumsum(cnt)[:-1]])
    has = cnt > 0
    out[has] = vs[start[has] + np.floor(q * (cnt[has] - 1)).astype(np.int64)]
    return out


def _label_extent(lab: np.ndarray, x: np.ndarray, n: int) -> np.ndarray:
    """Per label the extent ``max - min + 1`` of ``x`` (pixels); 0 where a label has no cells."""
    hi = np.full(n, -np.inf)
    lo = np.full(n, np.inf)
    np.maximum.at(hi, lab, x)
    np.minimum.at(lo, lab, x)
    return np.where(np.isfinite(hi), hi - lo + 1.0, 0.0)


@numba.njit(cache=True)
def _shadow_profiles(slab, bright, n, gap):  # pragma: no cover
    # Per row of the sweep frame (+col points away from the sun): each run of one shadow and
    # the bright run just after it (within `gap` cells: a crater's lit far wall). Per shadow,
    # the row with the longest run is kept (the lune's axis), with its lit run.
    best_sh = np.zeros(n, np.int64)
    best_lit = np.zeros(n, np.int64)
    rows, cols = slab.shape
    for r in range(rows):
        c = 0
        while c < cols:
            j = slab[r, c]
            if j == 0:
                c += 1
                continue
            a = c
            while c < cols and slab[r, c] == j:
                c += 1
            c2 = c
            g = 0
            while c2 < cols and g < gap and bright[r, c2] == 0 and slab[r, c2] == 0:
                c2 += 1
                g += 1
            nb = 0
            while c2 < cols and bright[r, c2] != 0:
                nb += 1
                c2 += 1
            if c - a > best_sh[j] or (c - a == best_sh[j] and nb > best_lit[j]):
                best_sh[j] = c - a
                best_lit[j] = nb
    return best_sh, best_lit


def background(img: np.ndarray, free: np.ndarray, sigma_px: float) -> np.ndarray:
    """Level of the plain under every cell: a Gaussian average of the free cells only
    (normalised convolution), at ``sigma_px`` and, where that sees too few free cells (inside
    a large feature), at four times the scale."""
    w = free.astype(np.float32)
    v = img.astype(np.float32) * w  # the image on the free cells, 0 elsewhere
    out = weak = None
    rows, cols = img.shape
    for s in (sigma_px, 4.0 * sigma_px):
        # Blurred on a grid coarser by f (area-averaged, then bilinear back): the same
        # smooth field at a fraction of the cost of a wide kernel. Full-size arrays are
        # reused in place (a 2560 px square holds 26 MB each).
        f = max(1, int(s // 3))
        small = (max(1, cols // f), max(1, rows // f))
        num, den = (cv2.resize(cv2.GaussianBlur(cv2.resize(a, small, interpolation=cv2.INTER_AREA),
                                                (0, 0), s / f), (cols, rows),
                               interpolation=cv2.INTER_LINEAR) for a in (v, w))
        low = den < 0.05
        np.maximum(den, 1e-6, out=den)
        est = np.divide(num, den, out=num)
        del den
        if out is None:
            out, weak = est, low
        else:
            out[weak] = est[weak]
            weak &= low
        del est, low
    del v, w
    if weak.any():  # no free cell anywhere near: the image's free mean
        out[weak] = float(img[free].mean()) if free.any() else float(img.mean())
    return out


@dataclass(frozen=True)
class PartMeasures:
    """What the steep-wall test and the elevation estimate read off the candidate parts.
    Index 0 of every per-label array is "none". Brightness is direct light relative to the
    plain (``direct = rho (1 + a) - a``, ``rho`` the image over the plain's level, ``a`` the
    fill light in shadow as a fraction of the plain)."""

    dlab: np.ndarray  # int32 labels of the dark parts
    blab: np.ndarray  # int32 labels of the bright parts
    slab: np.ndarray  # int32 labels of the shadows (8-connected dark cells in cast shadow)
    ambient: float  # a
    dark_area: np.ndarray
    bright_area: np.ndarray
    direct_dark: np.ndarray  # per dark part: its darkest level (dark_quantile)
    direct_bright: np.ndarray  # per bright part: its bright_quantile level
    direct_bright_hi: np.ndarray  # per bright part: its brightest level (1 - dark_quantile)
    saturated: np.ndarray  # per bright part: holds a cell at the image's ceiling (255)
    bright_ceiling: float  # direct level of the image's lone_bright_quantile
    shadow_px: np.ndarray  # per dark part: its cells in cast shadow
    rim_rho: np.ndarray  # per shadow: median crest brightness sun-ward of its edge (NaN: none)
    shadow_run_px: np.ndarray  # per shadow: its longest run along the sun (cells)
    lit_run_px: np.ndarray  # per shadow: the lit run right after that one (a far wall)
    shadow_width_px: np.ndarray  # per shadow: its extent across the sun
    # Per bright cell (raster order): row, column and direct level (``lit_cores`` reads a
    # lit part's cells one by one).
    bright_rows: np.ndarray
    bright_cols: np.ndarray
    bright_direct: np.ndarray  # float32

    def shadowed(self, min_px: int) -> np.ndarray:
        """Dark parts holding at least ``min_px`` cells of cast shadow."""
        return self.shadow_px >= min_px


def measure_parts(img8: np.ndarray, dark: np.ndarray, bright: np.ndarray, p: HazardParams,
                  az: float | None) -> PartMeasures:
    """Per-part brightness and per-shadow geometry (``az`` the sun azimuth, deg; None: no
    shadow geometry, every shadow's crest unknown)."""
    img = img8.astype(np.float32)
    back = background(img, ~(dark | bright), p.background_sigma_px)
    rho = img / np.maximum(back, 1.0)  # brightness relative to the plain around
    nd, dlab = cv2.connectedComponents(dark.astype(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    nb, blab = cv2.connectedComponents(bright.astype(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    shadow = dark & (rho < p.shadow_ratio)
    ns, slab = cv2.connectedComponents(shadow.astype(np.uint8), connectivity=8,
                                       ltype=cv2.CV_32S)
    # Fill light in shadow (sky, surroundings), from the shadows themselves: rho = (direct +
    # a) / (1 + a) with direct = 0 there.
    rs = rho[shadow]
    a_r = min(float(np.median(rs)), 0.5 * p.shadow_ratio) if rs.size >= 20 else 0.0
    amb = a_r / (1.0 - a_r)

    dr, dc = np.nonzero(dark)
    dl = dlab[dr, dc]
    rho_d = _label_quantile(dl, rho[dr, dc].astype(np.float64), nd, p.dark_quantile)
    br, bc = np.nonzero(bright)
    bl = blab[br, bc]
    rho_bv = rho[br, bc].astype(np.float64)
    rho_b = _label_quantile(bl, rho_bv, nb, p.bright_quantile)
    rho_b_hi = _label_quantile(bl, rho_bv, nb, 1.0 - p.dark_quantile)
    sat = np.zeros(nb, bool)
    sat[bl[img8[br, bc] >= 255]] = True
    # The brightest of the image: a lit wall alone must be among it to count, whatever the
    # sun (a slope's brightness grows as the sun sinks, and so does the plain's).
    ceiling = float(np.quantile(rho, p.lone_bright_quantile)) * (1.0 + amb) - amb

    sr, sc = np.nonzero(shadow)
    rim = np.full(ns, np.nan)
    run = lit = np.zeros(ns, np.int64)
    width = np.zeros(ns)
    if az is not None and ns > 1:
        v = direction_px(az)
        sl = slab[sr, sc]
        width = _label_extent(sl, -sc * v[1] + sr * v[0], ns)
        # Each shadow's sun-side edge: its cells whose neighbour one cell toward the sun is
        # lit; and the brightest cell within rim_reach_px toward the sun from each (the
        # crest a rim-cast shadow starts at, a camera's blur away; or the dimming wall a
        # self-shadow starts on, and the plain beyond it).
        rows, cols = shadow.shape

        def toward_sun(k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            nr, nc = sr + round(float(k * v[1])), sc + round(float(k * v[0]))
            inside = (nr >= 0) & (nr < rows) & (nc >= 0) & (nc < cols)
            return np.clip(nr, 0, rows - 1), np.clip(nc, 0, cols - 1), inside

        nr, nc, inside = toward_sun(1)
        edge = inside & ~shadow[nr, nc]
        crest = np.where(edge, rho[nr, nc], 0.0)
        for k in range(2, p.rim_reach_px + 1):
            nr, nc, inside = toward_sun(k)
            crest = np.maximum(crest, np.where(inside & ~shadow[nr, nc], rho[nr, nc], 0.0))
        rim = _label_quantile(sl[edge], crest[edge].astype(np.float64), ns, 0.5)
        # Each shadow's profile along the sun: its longest run and the lit far wall after it
        # (a bowl spans both), read row by row in the sweep frame.
        mat, size = sweep_frame(shadow.shape, az, away=True)
        warp = {"dsize": size, "flags": cv2.INTER_NEAREST, "borderMode": cv2.BORDER_CONSTANT,
                "borderValue": 0}
        # Labels through a float32 warp (exact below 2**24), back as int32: the sweep frame
        # can hold twice the image's cells.
        s_lab = cv2.warpAffine(slab.astype(np.float32), mat, **warp).astype(np.int32)
        s_br = cv2.warpAffine(bright.astype(np.uint8), mat, **warp)
        run, lit = _shadow_profiles(s_lab, s_br, ns, p.pair_gap_px)
    return PartMeasures(
        dlab=dlab, blab=blab, slab=slab, ambient=amb,
        dark_area=np.bincount(dl, minlength=nd).astype(np.float64),
        bright_area=np.bincount(bl, minlength=nb).astype(np.float64),
        direct_dark=np.nan_to_num(rho_d, nan=1.0) * (1.0 + amb) - amb,
        direct_bright=np.nan_to_num(rho_b, nan=0.0) * (1.0 + amb) - amb,
        direct_bright_hi=np.nan_to_num(rho_b_hi, nan=0.0) * (1.0 + amb) - amb,
        saturated=sat, bright_ceiling=ceiling, shadow_px=np.bincount(dlab[sr, sc], minlength=nd),
        rim_rho=rim, shadow_run_px=run, lit_run_px=lit, shadow_width_px=width,
        bright_rows=br.astype(np.int32), bright_cols=bc.astype(np.int32),  # half of int64
        bright_direct=(rho_bv * (1.0 + amb) - amb).astype(np.float32))


def steep_parts(m: PartMeasures, dark: np.ndarray, bright: np.ndarray, mpp: float,
                p: HazardParams, elev: float, shadow_elev: float | None = None
                ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Step 4: keep the cells whose shadow or shading says a wall steeper than
    ``max_slope_deg`` under a sun of ``elev`` deg (the method is in the
    ``planner.orbital.hazards`` docstring). Shadows are judged under ``shadow_elev`` (the
    highest sun the image allows; default ``elev``). Returns the kept dark and bright masks
    and a per-part table (for diagnostics)."""
    dlab, blab, slab = m.dlab, m.blab, m.slab
    nd, nb = len(m.dark_area), len(m.bright_area)
    # Shadows. A shadow cell is at most shadow_ratio as bright as the plain: a wall tilted
    # away from the sun by at least s_min. When s_min reaches max_slope_deg every shadow says
    # steep. Under a lower sun a shadow says only "steeper than about the sun", unless it is
    # rim-cast: cast by a sharp crest that faces the sun (a fresh rim, a rock's lit face),
    # not a smooth wall's self-shadow (a degraded bowl under a low sun). The test runs per
    # shadow, not per dark part: a dark part can string many shadows together.
    s_min = -float(tilt_from_brightness(p.shadow_ratio * (1.0 + m.ambient) - m.ambient,
                                        elev if shadow_elev is None else shadow_elev,
                                        p.photometry))
    # With the azimuth unknown a shadow's crest cannot be found: it is kept.
    rim_cast = np.nan_to_num(m.rim_rho, nan=np.inf) >= p.rim_min_ratio
    steep_shadow = rim_cast | (s_min >= p.max_slope_deg)
    steep_shadow[0] = False
    # Shading of an unshadowed dark part: its darkest wall's tilt away from the sun.
    slope_d = -tilt_from_brightness(np.clip(m.direct_dark, 0.0, None), elev, p.photometry)
    keep_d = (slope_d >= p.max_slope_deg) & ~m.shadowed(p.min_shadow_px)
    # A lit wall: its brightest level's tilt toward the sun; brighter (at its median) than any
    # slope can be is albedo (immature ejecta, a rock) and counts as steep. A lit wall is
    # kept alone only as albedo, or under a sun at or above max_slope_deg: below it every
    # steep wall facing away from the sun is in shadow, and a lit wall is kept with its
    # shadow (by pairing, below). A large one (a sunlit slope of the plain or of a degraded
    # bowl looks alike) needs the image's ceiling and lone_bright_margin_deg more.
    albedo = m.direct_bright > max_brightness(elev, p.photometry)
    slope_b = np.where(albedo, 90.0, tilt_from_brightness(m.direct_bright_hi, elev,
                                                          p.photometry))
    large = m.bright_area > p.lone_bright_max_frac * np.pi * (p.min_diameter_m / 2 / mpp) ** 2
    alone = (m.direct_bright_hi >= m.bright_ceiling) & (
        ~large | m.saturated & (slope_b >= p.max_slope_deg + p.lone_bright_margin_deg))
    keep_b = (slope_b >= p.max_slope_deg) & (albedo | alone)
    keep_d[0] = keep_b[0] = False
    kd = (keep_d[dlab] | steep_shadow[slab]) & dark
    kb = keep_b[blab] & bright
    # One hop of pairing: a part touching a kept group is the same feature (the lit wall of a
    # kept shadow, the shaded wall beside a kept halo) if it is of a size with the group: a
    # crater's shadow and lit wall are parts of one bowl, a sprawling lit slope touching a
    # small crater is not.
    dr, dc = np.nonzero(dark)
    br, bc = np.nonzero(bright)
    dl, bl = dlab[dr, dc], blab[br, bc]
    _, klab, kstat, _ = cv2.connectedComponentsWithStats((kd | kb).astype(np.uint8),
                                                          connectivity=8, ltype=cv2.CV_32S)
    kept_area = np.where(klab > 0, kstat[klab, cv2.CC_STAT_AREA], 0).astype(np.float32)
    near = cv2.dilate(kept_area, np.ones((3, 3), np.uint8))
    reach_d = np.zeros(nd, np.float32)
    np.maximum.at(reach_d, dl, near[dr, dc])
    reach_b = np.zeros(nb, np.float32)
    np.maximum.at(reach_b, bl, near[br, bc])
    join_d = (reach_d > 0) & (m.dark_area <= p.pair_area_ratio * reach_d)
    join_b = (reach_b > 0) & (m.bright_area <= p.pair_area_ratio * reach_b)
    join_d[0] = join_b[0] = False
    keep_dark = kd | (join_d[dlab] & dark)
    keep_bright = kb | (join_b[blab] & bright)
    # A hazard of min_diameter_m covers its disc: kept groups under min_hazard_area_frac of
    # it (and min_hazard_px) are texture or rocks below the size that matters.
    min_area = max(p.min_hazard_area_frac * np.pi * (p.min_diameter_m / 2.0 / mpp) ** 2,
                   p.min_hazard_px)
    kept = keep_dark | keep_bright
    _, glab, gstat, _ = cv2.connectedComponentsWithStats(kept.astype(np.uint8), connectivity=8,
                                                          ltype=cv2.CV_32S)
    big = gstat[:, cv2.CC_STAT_AREA] >= min_area
    big[0] = False
    keep_cells = big[glab]
    table = {"slope_dark_deg": slope_d, "slope_bright_deg": slope_b, "steep_shadow": steep_shadow,
             "rim_cast": rim_cast, "keep_dark": keep_d, "keep_bright": keep_b,
             "shadow_min_slope_deg": np.array(s_min)}
    return keep_dark & keep_cells, keep_bright & keep_cells, table
