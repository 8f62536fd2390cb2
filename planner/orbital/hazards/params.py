"""Detection settings (``HazardParams``) and the hazard kinds."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from planner.core.errors import InputError
from planner.orbital.sun import PHOTOMETRY

# Kinds of hazard told from the shading pattern (see labelling.classify); "unknown" also for
# the regions of a hazard map given as a mask.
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
    # The two MSER polarities run at once on images of up to this many pixels (OpenCV holds
    # about 70 bytes a pixel during a pass), one after the other above it.
    mser_concurrent_max_px: int = 4_194_304
    mser_min_diversity: float = 0.2
    # Gaussian pre-smoothing, pixels (0 = none). OpenCV's MSER takes only strict local
    # minima of its stability measure, so a blob whose edge jumps straight from its level to
    # the plain's with no intermediate levels (a drawn, not imaged, feature) can be missed;
    # a blur of ~0.7 px restores the ramp a real camera's point-spread function gives. It
    # also washes out 2-3 px features, so it is off by default for real and rendered images.
    blur_sigma_px: float = 0.0
    stretch_percentiles: tuple[float, float] = (0.5, 99.5)
    margin_frac: float = 0.25  # grow each dark part by this fraction of its radius...
    # ...and at least this many pixels: none, as the rover's configuration space has its own
    # margin for map error (a one-pixel ring would triple a 2-pixel hazard).
    min_margin_px: int = 0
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
    # The image's sun (its metadata: planner.core.illumination conventions), degrees; None =
    # estimated from the image (planner.orbital.sun): the azimuth from the dark->bright
    # offsets of paired features, the elevation from fresh bowls' shadows or the shading of
    # the darkest walls. The HazardMap says which (HazardMap.sun).
    sun_azimuth_deg: float | None = None
    sun_elevation_deg: float | None = None
    # Steep-wall test (step 4): a hazard has a wall steeper than max_slope_deg (degraded
    # craters' walls reach ~17 deg, fresh ones' 25-40) by its shadow or its shading.
    max_slope_deg: float = 20.0
    # Cells darker than this fraction of the plain are cast shadow (fill light only: the
    # scene's shadows sit at ~0.04 of the plain, real NAC shadows at 0.1-0.2 with the
    # camera's blur); a dark part with min_shadow_px of them is shadowed.
    shadow_ratio: float = 0.3
    min_shadow_px: int = 3
    # A shadow is rim-cast (a fresh crater's, a rock's) when, within rim_reach_px toward the
    # sun from its edge, the cells reach rim_min_ratio of the plain's brightness: a crest
    # that faces the sun. A smooth wall's self-shadow (a degraded bowl under a low sun)
    # starts on a wall that faces away and is dimmer than the plain.
    rim_min_ratio: float = 1.1
    rim_reach_px: int = 3
    dark_quantile: float = 0.15  # a dark part's darkest level: this quantile of its cells
    # A bright part's level for the albedo test: its median (its brightest cells carry the
    # noise); its slope is read from its 1 - dark_quantile level.
    bright_quantile: float = 0.5
    # A bright part over this many min_diameter_m discs is kept alone only as albedo, or at
    # the image's ceiling with a brightness that implies lone_bright_margin_deg more than
    # max_slope_deg (a sunlit slope of the plain looks like a lit crater wall).
    # A bright part alone must also reach the image's lone_bright_quantile brightness: the
    # plain's own lit slopes brighten as the sun sinks, and an elevation misjudged by a few
    # degrees must not turn them all into hazards.
    lone_bright_max_frac: float = 12.0
    lone_bright_margin_deg: float = 5.0
    lone_bright_quantile: float = 0.99
    # A shadowed dark part is cut to its shadow and the cells within this many pixels of it
    # (planner.orbital.hazards.shape): its level set spreads over dim walls and plain.
    shadow_reach_px: float = 2.0
    lit_reach_px: float = 4.0  # ...and a lit wall kept for it, to this many pixels of it
    # A compact lit core that implies a steep wall is kept under a sun below this
    # (planner.orbital.hazards.lit_cores): where the plain's lit slopes swallow small walls.
    lit_core_max_sun_deg: float = 25.0
    pair_gap_px: int = 1  # a lit far wall may start this many cells after its shadow ends
    pair_area_ratio: float = 2.0  # a part joins a kept group up to this many times its area
    background_sigma_px: float = 12.0  # scale of the plain's level around features
    # A kept group is a hazard from this fraction of the min_diameter_m disc (a shadow is
    # only part of its crater) and min_hazard_px cells up (fewer are texture or noise).
    min_hazard_area_frac: float = 0.3
    min_hazard_px: int = 3
    # Photometric function the shading is inverted with (planner.orbital.sun): the scene's
    # renderer and real maria follow lunar-Lambert (McEwen 1991).
    photometry: str = "lunar-lambert"
    # Sun elevation estimate, when the image does not give it: from at least sun_min_bowls
    # rim-cast shadows with a lit far wall, sun_min_shadow_width_px or more across; else
    # from the darkest level of unshadowed dark parts of sun_min_feature_px cells and more
    # (at least sun_min_features of them), whose steepest sun_fresh_quantile are taken for
    # fresh bowls' walls.
    sun_min_bowls: int = 8
    # The shadows' bound on the elevation (a given one above it is lowered to it; shadows are
    # judged under it) needs this many bowls.
    sun_min_bound_bowls: int = 20
    sun_min_shadow_width_px: int = 3
    sun_min_feature_px: int = 6
    sun_min_features: int = 20
    sun_fresh_quantile: float = 0.98
    # False: no steep-wall test, every contrasted feature is kept (high recall, low
    # precision), as also when the elevation is neither given nor estimable.
    steep_test: bool = True

    def validate(self) -> None:
        """Raise ``InputError`` naming the first setting out of range."""
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in _FLAGS:
                if not isinstance(v, bool):
                    raise InputError(f"hazard params: {f.name} must be true or false, got {v!r}")
                continue
            if f.name == "photometry":
                if v not in PHOTOMETRY:
                    raise InputError(f"hazard params: photometry must be one of "
                                     f"{', '.join(PHOTOMETRY)}, got {v!r}")
                continue
            for x in (v if isinstance(v, tuple) else (v,)):
                if x is None and f.name in _OPTIONAL:
                    continue
                whole = f.name in _INTEGERS
                types = (int, np.integer) if whole else (int, float, np.integer, np.floating)
                if isinstance(x, bool) or not isinstance(x, types) or not math.isfinite(x):
                    kind = "an integer" if whole else "a finite number"
                    raise InputError(f"hazard params: {f.name} must be {kind}, got {v!r}")

        def need(ok: bool, what: str) -> None:
            if not ok:
                raise InputError(f"hazard params: {what}")

        need(0 < self.min_diameter_m < self.max_diameter_m,
             f"hazard sizes must satisfy 0 < min_diameter_m < max_diameter_m, got "
             f"{self.min_diameter_m} m, {self.max_diameter_m} m")
        need(self.mser_concurrent_max_px >= 0, f"mser_concurrent_max_px must be >= 0, got "
             f"{self.mser_concurrent_max_px}")
        need((self.mser_delta is None or self.mser_delta >= 1) and self.min_area_px >= 1,
             f"mser_delta and min_area_px must be >= 1, got {self.mser_delta}, "
             f"{self.min_area_px}")
        need(self.min_area_frac > 0 and self.mser_max_variation > 0
             and 0 <= self.mser_min_diversity < 1,
             f"min_area_frac and mser_max_variation must be > 0 and mser_min_diversity in "
             f"[0, 1), got {self.min_area_frac}, {self.mser_max_variation}, "
             f"{self.mser_min_diversity}")
        need(len(self.stretch_percentiles) == 2, "stretch_percentiles must be (low, high)")
        lo, hi = self.stretch_percentiles
        need(0 <= lo < hi <= 100, f"stretch_percentiles must satisfy 0 <= low < high <= 100, "
             f"got {lo}, {hi}")
        need(self.margin_frac >= 0 and self.min_margin_px >= 0 and self.max_margin_m >= 0,
             "margin_frac, min_margin_px and max_margin_m must be >= 0")
        need(min(self.blur_sigma_px, self.min_contrast_z, self.min_contrast_sigma,
                 self.core_sigma, self.min_hazard_area_frac) >= 0,
             "blur_sigma_px, min_contrast_z, min_contrast_sigma, core_sigma and "
             "min_hazard_area_frac must be >= 0")
        need(self.sprawl_min_diameter_m > 0 and 0 <= self.min_fill <= 1,
             f"sprawl_min_diameter_m must be > 0 and min_fill in [0, 1], got "
             f"{self.sprawl_min_diameter_m}, {self.min_fill}")
        need(self.noise_floor > 0 and self.ring_px >= 1 and self.rock_max_diameter_m > 0
             and self.min_hazard_px >= 1,
             "noise_floor and rock_max_diameter_m must be > 0, ring_px and min_hazard_px >= 1")
        e = self.sun_elevation_deg
        need(e is None or 0.0 < e <= 90.0,
             f"sun_elevation_deg must be in (0, 90] deg or None, got {e}")
        need(0.0 <= self.dark_quantile < 0.5 and 0.0 < self.shadow_ratio < 1.0
             and 0.0 <= self.bright_quantile <= 1.0,
             f"dark_quantile must be in [0, 0.5), bright_quantile in [0, 1] and shadow_ratio "
             f"in (0, 1), got {self.dark_quantile}, {self.bright_quantile}, "
             f"{self.shadow_ratio}")
        need(0.0 < self.max_slope_deg < 90.0,
             f"max_slope_deg must be in (0, 90) deg, got {self.max_slope_deg}")
        need(self.rim_min_ratio >= 0 and self.rim_reach_px >= 1 and self.min_shadow_px >= 1,
             f"rim_min_ratio must be >= 0, rim_reach_px and min_shadow_px >= 1, got "
             f"{self.rim_min_ratio}, {self.rim_reach_px}, {self.min_shadow_px}")
        need(self.lone_bright_max_frac > 0 and self.lone_bright_margin_deg >= 0
             and 0.0 <= self.lone_bright_quantile <= 1.0,
             "lone_bright_max_frac must be > 0, lone_bright_margin_deg >= 0 and "
             "lone_bright_quantile in [0, 1]")
        need(min(self.sun_min_bowls, self.sun_min_shadow_width_px, self.sun_min_feature_px,
                 self.sun_min_features, self.sun_min_bound_bowls) >= 1
             and 0.0 < self.sun_fresh_quantile <= 1.0,
             "sun_min_bowls, sun_min_bound_bowls, sun_min_shadow_width_px, sun_min_feature_px "
             "and sun_min_features must be >= 1 and sun_fresh_quantile in (0, 1]")
        need(self.shadow_reach_px >= 0 and self.lit_reach_px >= 0,
             f"shadow_reach_px and lit_reach_px must be >= 0, got {self.shadow_reach_px}, "
             f"{self.lit_reach_px}")
        need(0.0 <= self.lit_core_max_sun_deg <= 90.0,
             f"lit_core_max_sun_deg must be in [0, 90] deg, got {self.lit_core_max_sun_deg}")
        need(self.background_sigma_px > 0 and self.pair_area_ratio > 0
             and self.pair_gap_px >= 0,
             "background_sigma_px and pair_area_ratio must be > 0, pair_gap_px >= 0")


_INTEGERS = frozenset({"min_area_px", "mser_concurrent_max_px", "mser_delta", "min_margin_px",
                       "ring_px", "pair_gap_px",
                       "min_shadow_px", "sun_min_feature_px", "sun_min_features",
                       "sun_min_shadow_width_px", "sun_min_bowls", "rim_reach_px",
                       "min_hazard_px", "sun_min_bound_bowls"})
_FLAGS = frozenset({"steep_test"})
_OPTIONAL = frozenset({"mser_delta", "sun_azimuth_deg", "sun_elevation_deg"})
