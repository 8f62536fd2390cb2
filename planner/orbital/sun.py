"""The sun of an orbital image, from the image itself: the photometry of a tilted wall, and the
sun elevation and azimuth estimated from the shadows and shading of its craters when the
image's metadata does not give them.

Photometry. Seen from nadir, a facet tilted by ``s`` toward the sun (negative: away) under a
sun of elevation ``e`` has incidence cosine ``mu0 = sin(e + s)`` and emission cosine
``mu = cos s``; its brightness relative to flat ground is ``R(mu0, mu) / R(sin e, 1)`` with
``R`` lunar-Lambert (McEwen 1991; the weight ``L`` of the phase ``90 - e``) or Lambert, the
same functions the scene renderer uses (``planner.core.illumination.reflectance``). On
``-e <= s <= 90 - e`` that ratio grows monotonically with ``s`` (for Lommel-Seeliger its
derivative has the sign of ``cos e``), so a brightness gives one tilt (``tilt_from_brightness``);
a tilt beyond ``-e`` is in shadow, and a brightness above the ratio's maximum is albedo (fresh
ejecta, a rock), not slope.

The elevation from one image. For slopes small enough that shading is linear, an image of a
terrain ``z`` under elevation ``e`` is nearly the image of ``k z`` under ``atan(k tan e)``
(shading and shadows both scale with ``tan(slope) / tan(e)``): the image fixes the slopes of
its features only relative to each other. A prior on one population breaks the tie: fresh
simple craters are bowls of rim-to-floor depth/diameter about 0.2 (Pike 1974), whose walls
reach ``atan(4 x 0.2) = 38.7 deg`` at the rim (a paraboloid). Two estimates use it:

- ``elevation_from_shadows``: fresh bowls, told by their rim-cast shadows (a test that needs
  no elevation, ``planner.orbital.hazards.steep``), each with its shadow's run ``L`` and the
  lit far wall after it along the sun (together the bowl ``D``). The shadow cast by the
  sun-side rim of a paraboloid bowl runs ``L = D (1 - q)``, ``q = tan e / (4 d / D)``, so
  ``tan e = 4 (d / D) (1 - L / D)`` with the bowls' (area-weighted) median ``L / D``;
- ``elevation_from_shading``, when too few bowls cast a shadow (a sun above their walls): the
  elevation at which the steepest of the darkest unshadowed walls (a high quantile of their
  slopes, ``tilt_from_brightness``) are as steep as the prior's rim.

The azimuth comes from the dark-to-bright offsets of paired features (craters outnumber raised
features, so a crater's lit wall lies away from the sun):
``planner.orbital.hazards.labelling.estimate_azimuth``.

How well, on the built-in scene (``bench/bench_detection_real.py``, ``docs/detection.md``):
within a few degrees from 15 to 60 deg; a 10 deg sun reads some degrees high (a shadow that
fills most of its bowl leaves a lit run of a pixel or two), and above about 65 deg neither
shadows nor dark walls remain and the elevation stays unknown. What it cannot do: an image
whose craters are all degraded has no feature as steep as the prior and its elevation comes
out too high; real small fresh craters are shallower than Pike's 0.2 (about 0.1-0.17 below a
few hundred metres), which biases the estimate low. ``SunEstimate`` says how many features
it rests on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.core.errors import InputError
from planner.core.illumination import lunar_lambert_L, reflectance

PHOTOMETRY = ("lunar-lambert", "lambert")
# Where an angle of the sun came from; "bounded": given, but higher than the image's shadows
# allow, and lowered to their bound (elevation_bound_from_shadows).
SOURCES = ("given", "estimated", "bounded", "unknown")
# The deepest fresh simple craters: rim-to-floor depth/diameter about 0.2 (Pike 1974) with a
# generous allowance for the scatter and a raised rim; a shadow filling its bowl more than
# such a bowl's allows at some elevation shows the sun is lower than that.
MAX_FRESH_DEPTH_RATIO = 0.3
# Pike (1974): fresh simple craters have depth/diameter ~0.2; a paraboloid of that ratio has
# its steepest wall at the rim, atan(4 d / D).
FRESH_DEPTH_RATIO = 0.2
FRESH_WALL_DEG = float(np.degrees(np.arctan(4.0 * FRESH_DEPTH_RATIO)))
_TILT_STEP_DEG = 0.05


def _check(elev_deg: float, photometry: str) -> None:
    if not (np.isfinite(elev_deg) and 0.0 < elev_deg <= 90.0):
        raise InputError(f"sun elevation must be in (0, 90] deg, got {elev_deg}")
    if photometry not in PHOTOMETRY:
        raise InputError(f"photometry must be one of {', '.join(PHOTOMETRY)}, "
                         f"got {photometry!r}")


def brightness_of_tilt(tilt_deg: np.ndarray, elev_deg: float,
                       photometry: str = "lunar-lambert") -> np.ndarray:
    """Direct-light brightness relative to flat ground (0 in shadow) of facets tilted by
    ``tilt_deg`` toward the sun (negative: away), seen from nadir under elevation ``elev_deg``."""
    _check(elev_deg, photometry)
    s = np.radians(np.asarray(tilt_deg, dtype=np.float64))
    e = np.radians(elev_deg)
    big_l = lunar_lambert_L(90.0 - elev_deg)
    flat = reflectance(np.array(np.sin(e)), np.array(1.0), photometry, big_l)
    return reflectance(np.sin(e + s), np.cos(s), photometry, big_l) / flat


def _table(elev_deg: float, photometry: str) -> tuple[np.ndarray, np.ndarray]:
    tilt = np.arange(-elev_deg, 90.0 - elev_deg + _TILT_STEP_DEG / 2, _TILT_STEP_DEG)
    rho = brightness_of_tilt(tilt, elev_deg, photometry)
    return np.maximum.accumulate(rho), tilt  # monotone (guards rounding at the ends)


def max_brightness(elev_deg: float, photometry: str = "lunar-lambert") -> float:
    """The brightest any slope can look (a wall facing the sun); brighter is albedo."""
    return float(_table(elev_deg, photometry)[0][-1])


def tilt_from_brightness(direct: np.ndarray, elev_deg: float,
                         photometry: str = "lunar-lambert") -> np.ndarray:
    """Tilt toward the sun (deg, negative: away) that gives the direct-light brightness
    ``direct`` (relative to flat ground); 0 or less gives ``-elev_deg`` (shadow: at least
    that steep), above ``max_brightness`` gives ``90 - elev_deg``."""
    rho, tilt = _table(elev_deg, photometry)
    return np.interp(np.asarray(direct, dtype=np.float64), rho, tilt)


@dataclass(frozen=True)
class SunEstimate:
    """The sun of an image as detection used it: each angle with where it came from
    (``"given"``: the caller or the image's metadata; ``"estimated"``: from the image;
    ``"bounded"``: given, but higher than the image's shadows allow and lowered to their
    bound; ``"unknown"``: neither). ``features`` counts the crater-like features the
    elevation estimate (or bound) rests on, ``shadowed`` those of them with a shadow;
    ``given_elevation_deg`` keeps a bounded elevation as it was given."""

    sun_elevation_deg: float | None
    sun_azimuth_deg: float | None
    elevation_source: str
    azimuth_source: str
    features: int = 0
    shadowed: int = 0
    given_elevation_deg: float | None = None
    elevation_bound_deg: float | None = None  # the highest the shadows allow (None: too few)

    @property
    def estimated(self) -> bool:
        return "estimated" in (self.elevation_source, self.azimuth_source)

    def to_dict(self) -> dict[str, float | int | str | None]:
        return {"sun_elevation_deg": self.sun_elevation_deg,
                "sun_azimuth_deg": self.sun_azimuth_deg,
                "elevation_source": self.elevation_source,
                "azimuth_source": self.azimuth_source,
                "features": self.features, "shadowed": self.shadowed,
                "given_elevation_deg": self.given_elevation_deg,
                "elevation_bound_deg": self.elevation_bound_deg}


def elevation_from_shadows(shadow_run_px: np.ndarray, bowl_run_px: np.ndarray,
                           width_px: np.ndarray,
                           depth_ratio: float = FRESH_DEPTH_RATIO) -> float:
    """Sun elevation (deg) from fresh bowls' shadows: in a paraboloid bowl of depth/diameter
    ``depth_ratio`` (rim to floor) the shadow cast by the sun-side rim runs ``L = D (1 - q)``
    along the sun, ``q = tan e / (4 depth_ratio)``; so ``tan e = 4 depth_ratio (1 - L / D)``.
    ``L / D`` is the median over the bowls (``shadow_run_px`` over ``bowl_run_px``, the run
    of shadow and lit far wall along the sun), weighted by the shadows' area
    (``width_px ** 2``): a few-pixel shadow's run is quantised, a large one's is not."""
    frac = np.clip(np.asarray(shadow_run_px, float)
                   / np.maximum(np.asarray(bowl_run_px, float), 1e-9), 0.0, 1.0)
    if len(frac) == 0:
        raise InputError("sun elevation estimate: no shadowed bowl in the image")
    median = _weighted_quantile(frac, np.asarray(width_px, float) ** 2, 0.5)
    return float(np.degrees(np.arctan(4.0 * depth_ratio * (1.0 - median))))


def _weighted_quantile(x: np.ndarray, w: np.ndarray, q: float) -> float:
    order = np.argsort(x)
    cum = np.cumsum(w[order])
    return float(x[order][min(np.searchsorted(cum, q * cum[-1]), len(x) - 1)])


def elevation_bound_from_shadows(shadow_run_px: np.ndarray, bowl_run_px: np.ndarray,
                                 max_depth_ratio: float = MAX_FRESH_DEPTH_RATIO,
                                 quantile: float = 0.25) -> float:
    """The highest sun elevation (deg) the bowls' shadows allow: each bowl whose shadow fills
    ``L / D`` of it along the sun needs ``tan e <= 4 (d / D) (1 - L / D)``, here with the
    deepest plausible fresh bowl and the ``quantile`` of the bowls, counted alike (a
    generous bound: weighted by area, as the estimate is, it reads lower, and it then
    dismisses the shadows of the deep bowls that fill grazing-sun NAC tiles; see
    ``docs/detection.md``). A given elevation above it contradicts the image."""
    frac = np.clip(np.asarray(shadow_run_px, float)
                   / np.maximum(np.asarray(bowl_run_px, float), 1e-9), 0.0, 1.0)
    if len(frac) == 0:
        raise InputError("sun elevation bound: no shadowed bowl in the image")
    lit = float(np.quantile(1.0 - frac, quantile))
    return float(np.degrees(np.arctan(4.0 * max_depth_ratio * lit)))


def elevation_from_shading(direct_dark: np.ndarray, photometry: str = "lunar-lambert",
                           quantile: float = 0.98, prior_wall_deg: float = FRESH_WALL_DEG,
                           bounds_deg: tuple[float, float] = (2.0, 88.0)) -> float:
    """Sun elevation (deg) from unshadowed walls: the elevation at which the ``quantile`` of
    the walls' slopes (from their darkest brightness, ``tilt_from_brightness``) equals
    ``prior_wall_deg`` (a fresh bowl's rim slope); clipped to ``bounds_deg``."""
    d = np.clip(np.asarray(direct_dark, dtype=np.float64), 0.0, None)
    if len(d) == 0:
        raise InputError("sun elevation estimate: no crater-like feature in the image")

    def stat(e: float) -> float:
        return float(np.quantile(-tilt_from_brightness(d, e, photometry), quantile))

    lo, hi = bounds_deg
    if stat(lo) >= prior_wall_deg:
        return lo
    if stat(hi) <= prior_wall_deg:
        return hi
    for _ in range(30):  # to ~1e-7 deg: the slope a brightness implies grows with e
        mid = 0.5 * (lo + hi)
        if stat(mid) < prior_wall_deg:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def pair_slope_deg(direct_lit: np.ndarray, direct_shaded: np.ndarray, elev_deg: float,
                   photometry: str = "lunar-lambert") -> np.ndarray:
    """Wall slope (deg) of bowls from the brightness of their lit and shaded walls (direct
    light relative to flat ground): the ``s`` at which ``(B(s) - B(-s)) / (B(s) + B(-s))``,
    ``B = brightness_of_tilt``, equals the measured contrast. The ratio does not depend on
    the albedo or the plain's level (both walls share them); for Lambert it is
    ``tan s / tan e`` exactly. A shaded wall in shadow gives the ratio 1, i.e. at least
    ``elev_deg``: the pair cannot tell a steeper wall."""
    _check(elev_deg, photometry)
    s = np.append(np.arange(0.0, elev_deg, _TILT_STEP_DEG), elev_deg)
    up = brightness_of_tilt(s, elev_deg, photometry)
    down = brightness_of_tilt(-s, elev_deg, photometry)  # 0 at s = elev: the shadow's edge
    ratio = np.maximum.accumulate((up - down) / np.maximum(up + down, 1e-12))
    hi = np.clip(np.asarray(direct_lit, dtype=np.float64), 0.0, None)
    lo = np.clip(np.asarray(direct_shaded, dtype=np.float64), 0.0, None)
    measured = (hi - lo) / np.maximum(hi + lo, 1e-12)
    return np.interp(measured, ratio, s)
