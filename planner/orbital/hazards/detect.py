"""The detection pipeline: image -> 8 bits -> candidate parts (MSER) -> the sun (given or
estimated) -> steep-wall test -> margins and hazards (see ``planner.orbital.hazards``)."""

from __future__ import annotations

import cv2
import numpy as np

from planner.core.errors import InputError
from planner.core.raster import check_image, to_uint8
from planner.orbital.hazards.labelling import (
    HazardMap,
    estimate_azimuth,
    grow_and_label,
    pair_offsets,
)
from planner.orbital.hazards.lit_cores import steep_lit_cores
from planner.orbital.hazards.mser import candidate_parts
from planner.orbital.hazards.params import HazardParams
from planner.orbital.hazards.shape import trim_to_shadows
from planner.orbital.hazards.steep import PartMeasures, measure_parts, steep_parts
from planner.orbital.sun import (
    SunEstimate,
    elevation_bound_from_shadows,
    elevation_from_shading,
    elevation_from_shadows,
)


def _bowls(m: PartMeasures, p: HazardParams) -> np.ndarray:
    """Shadows read as fresh bowls: rim-cast, with a lit far wall after them, a few cells
    across."""
    rim_cast = np.nan_to_num(m.rim_rho, nan=0.0) >= p.rim_min_ratio
    bowl = rim_cast & (m.lit_run_px > 0) & (m.shadow_width_px >= p.sun_min_shadow_width_px)
    bowl[0] = False
    return bowl


def _estimate_elevation(m: PartMeasures, p: HazardParams) -> tuple[float | None, int, int]:
    """Sun elevation from the dark parts (``planner.orbital.sun``), the number of features it
    rests on and how many of them are shadowed bowls; None when too few features.

    Fresh bowls, told by their rim-cast shadows (a test that needs no elevation), give it by
    their shadows' lengths; an image with too few of them (a sun above their walls) gives it
    by the shading of its darkest unshadowed walls."""
    run, lit, width = m.shadow_run_px, m.lit_run_px, m.shadow_width_px
    bowl = _bowls(m, p)
    if int(bowl.sum()) >= p.sun_min_bowls:
        e = elevation_from_shadows(run[bowl], (run + lit)[bowl], width[bowl])
        return e, int(bowl.sum()), int(bowl.sum())
    walls = (m.dark_area >= p.sun_min_feature_px) & ~m.shadowed(p.min_shadow_px)
    walls[0] = False
    if int(walls.sum()) < p.sun_min_features:
        return None, int(walls.sum()), int(bowl.sum())
    e = elevation_from_shading(m.direct_dark[walls], p.photometry, p.sun_fresh_quantile)
    return e, int(walls.sum()), int(bowl.sum())


def _outside(mask: np.ndarray, exclude: np.ndarray, frac: float) -> np.ndarray:
    """``mask`` without its connected parts that lie ``frac`` or more inside ``exclude``."""
    n, lab = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    inside = np.bincount(lab[mask & exclude], minlength=n) / np.maximum(
        np.bincount(lab[mask], minlength=n), 1)
    return mask & ~(inside >= frac)[lab]


def detect_hazards(image: np.ndarray, mpp: float, params: HazardParams | None = None, *,
                   exclude: np.ndarray | None = None) -> HazardMap:
    """Obstacles of ``min_diameter_m`` to ``max_diameter_m`` in a grayscale orbital image.

    ``mpp`` is metres per pixel. Returns the occupancy grid ``W`` and the hazard regions.
    The sun (``params.sun_elevation_deg``, ``params.sun_azimuth_deg``, degrees: the image's
    metadata) is estimated from the image where not given (``HazardMap.sun`` says which);
    with it, only features whose shading or shadow implies a steep wall are kept
    (``params.steep_test=False`` keeps every contrasted feature). ``exclude`` (bool, the
    image's shape) marks ground that is not a hazard of this map, e.g. the target pit: parts
    lying mostly inside it are dropped (the pit's own shadow and walls, which would otherwise
    grow a margin over its rim).
    """
    p = params or HazardParams()
    p.validate()
    img = check_image(image, mpp)
    mpp = float(mpp)
    img8 = to_uint8(img, p.stretch_percentiles)
    dark, bright, sigma, n_terrain, n_faint = candidate_parts(img8, mpp, p)
    counts = {"terrain_dropped": n_terrain, "low_contrast_dropped": n_faint}
    if exclude is not None:
        ex = np.asarray(exclude, dtype=bool)
        if ex.shape != img8.shape:
            raise InputError(f"exclude mask: expected shape {img8.shape}, got {ex.shape}")
        dark, bright = _outside(dark, ex, 0.5), _outside(bright, ex, 0.5)
    az, az_src = p.sun_azimuth_deg, "given"
    if az is None:
        az = estimate_azimuth(pair_offsets(dark, bright))
        az_src = "unknown" if az is None else "estimated"
    m = measure_parts(img8, dark, bright, p, az)
    # The highest elevation the bowls' shadows allow (None: too few bowls). A given
    # elevation above it (a guess, a wrong label) is lowered to it; and a shadow is dismissed
    # as a gentle wall's self-shadow only when even that highest sun would not make it
    # steep, so that neither a guessed nor an estimated elevation decides it.
    bowl = _bowls(m, p)
    bound = None
    if int(bowl.sum()) >= p.sun_min_bound_bowls:
        run, lit = m.shadow_run_px[bowl], m.lit_run_px[bowl]
        bound = elevation_bound_from_shadows(run, run + lit)
    elev, el_src, n_feat, n_sh, given = p.sun_elevation_deg, "given", 0, 0, None
    if elev is None:
        elev, n_feat, n_sh = _estimate_elevation(m, p)
        el_src = "unknown" if elev is None else "estimated"
    elif bound is not None and elev > bound:
        elev, el_src, given = bound, "bounded", p.sun_elevation_deg
        n_feat = n_sh = int(bowl.sum())
    sun = SunEstimate(elev, az, el_src, az_src, n_feat, n_sh, given, bound)
    if p.steep_test and elev is not None:
        n0 = int((dark | bright).sum())
        # Read before steep_parts keeps or drops whole parts: a core is a few cells of one.
        cores = steep_lit_cores(m, bright, mpp, p, elev)
        dark, bright, table = steep_parts(m, dark, bright, mpp, p, elev,
                                          elev if bound is None else bound)
        dark, bright = trim_to_shadows(m, dark, bright, p, table["keep_bright"])
        bright |= cores & ~dark
        counts["gentle_cells_dropped"] = n0 - int((dark | bright).sum())
    return grow_and_label(dark, bright, mpp, p, sigma, counts, sun)
