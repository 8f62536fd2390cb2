"""Hazard detection in an orbital image with MSER (Lavin, Sec. II-A), and its scoring.

Craters, rocks and mounds of ``min_diameter_m`` (2 m) and more are obstacles; features wider
than ``max_diameter_m`` are terrain (a plain, a canyon, the pit itself) and are not. Under a low
sun a crater is a dark shadow on its sun-side inner wall beside a bright sunlit far wall; a rock
or mound is a bright sun-facing side with a dark cast shadow behind it; a fresh crater also has a
bright ejecta halo, the main sign of a small one under a high sun. So both polarities are
detected: MSER on the image (bright regions) and on its inverse (dark regions).

Steps: (1) MSER, both polarities; the union of each polarity's regions split into connected
*parts*. (2) Each part is trimmed to its *core*, the cells that differ from the ring of free
cells just outside it by ``core_sigma`` noise deviations (MSER's outermost region of a nest
creeps into the plain around a shadow); a part wholly enclosed by other parts (a shadow-filled
bowl inside its lit wall and halo) is compared with the plain's level around it instead.
(3) A part is kept when it is at least the minimum size, not terrain-sized or sprawling, and
differs from its ring by ``min_contrast_z`` standard errors and ``min_contrast_sigma``
deviations of the image noise. (4) The sun (given, or estimated: ``planner.orbital.sun``) and
the *steep-wall test* (below) keep only steep features, each cut to its shape: a shadowed
part to its shadow and ``shadow_reach_px`` around it, a lit wall kept for its shadow to
``lit_reach_px`` of it (``shape.py``); under a sun below ``lit_core_max_sun_deg`` a lit
part's compact core whose own cells imply a steep sun-facing wall is kept too (``lit_cores.py``:
a small crater's far wall that MSER merged with the lit slopes around it). (5) Dark parts grow
by ``margin_frac`` of their radius (a shadow is only part of its crater). (6) Hazards are the
8-connected components of the result, so a crater's shadow and lit wall are one hazard and the
region list agrees with the occupancy grid ``W``.

Steep-wall test (step 4). Contrast alone cannot tell a fresh crater (depth/D ~0.2, walls
25-40 deg: a hazard) from a degraded one (depth/D <= ~0.1, walls <= ~17 deg: terrain); on a
mature plain the degraded ones are ~80 times more numerous. Brightness ``rho`` is measured
against the level of the plain around each feature (a Gaussian average of the cells outside
all parts), with the fill light in shadow taken from the shadows themselves.

- A *shadow* (cells under ``shadow_ratio`` of the plain) says a wall tilted away from the sun
  by at least about the sun's elevation. Under a sun high enough that this bound reaches
  ``max_slope_deg`` every shadow is steep. Under a lower sun a degraded bowl casts a shadow
  too, a self-shadow on a smooth wall that dims into it; a fresh rim (or a rock's lit face)
  casts its shadow from a crest that faces the sun, brighter than the plain a pixel or three
  sun-ward of the shadow's edge (``rim_min_ratio``, ``rim_reach_px``). So a shadow is kept
  when rim-cast or under a high sun. The test runs per shadow and needs no elevation below
  ``max_slope_deg``: a guessed elevation cannot swing it.
- An unshadowed dark part is kept when its darkest level, inverted with the photometric model
  (lunar-Lambert by default, ``planner.orbital.sun.tilt_from_brightness``), implies a wall of
  ``max_slope_deg`` or more.
- A bright part is kept when brighter at its median than any slope can be (albedo: immature
  ejecta, a rock), or, under a sun of ``max_slope_deg`` or more, when its brightest level
  implies a steep sun-facing wall (a large one only at the image's ceiling with a margin: a
  sunlit slope of the plain looks like a lit crater wall). Under a lower sun every steep wall
  facing away from the sun is in shadow, and a lit wall counts only beside its shadow.

A part touching a kept group and at most ``pair_area_ratio`` times its size joins it (a
crater's lit wall beside its shadow), and kept groups smaller than ``min_hazard_area_frac`` of
the ``min_diameter_m`` disc are dropped. ``steep_test=False`` keeps every contrasted feature
(high recall, low precision), as does an image whose elevation is neither given nor estimable.

Limits: at 1 m/px a 2 m crater spans two pixels and its rim and halo are below a pixel; under a
sun of 10 deg such a crater's shadow looks like a degraded crater's self-shadow, its lit wall
is past the 8-bit ceiling, and two thirds of the 2-3 m fresh craters of the built-in scene are
missed (a third at 15 deg; ``docs/detection.md``). On
real NAC tiles under a grazing sun, the cast shadows alone cover 12-23 % of the ground.

Input levels: MSER works on 8 bits. 8-bit images are used as they are; 16-bit (and float)
images are mapped linearly from their 0.5 and 99.5 percentiles (``stretch_percentiles``,
robust to hot and dead pixels) onto 0..255, compressing only (see
``planner.core.raster.to_uint8``).

Everything is array work (OpenCV MSER, connected components, distance transform, bincount);
the only Python loop over regions builds the result list.

Modules, one concern each: ``params`` (``HazardParams``, ``KINDS``), ``mser`` (steps 1-3),
``steep`` (step 4 and the per-part measures), ``shape`` and ``lit_cores`` (step 4's marks),
``labelling`` (steps 5-6, the azimuth estimate and the kinds; the result types
``HazardRegion`` and ``HazardMap``), ``detect`` (the pipeline, ``detect_hazards``),
``resolution`` (the smallest hazard an image resolves) and ``scoring``
(``evaluate_detection`` against truth discs).
"""

import importlib
from typing import Any

from planner.core.raster import check_image, to_uint8
from planner.orbital.hazards.params import KINDS, HazardParams

# The detector's names load on first use: importing the settings (planner.config does, and
# with it every command and study) must not load OpenCV and numba.
_LAZY = {
    "detect_hazards": "detect", "HazardMap": "labelling", "HazardRegion": "labelling",
    "hazard_map_from_mask": "labelling", "noise_sigma": "mser",
    "DetectionScore": "scoring", "evaluate_detection": "scoring",
    "read_box_labels": "scoring", "shadowed_boxes": "scoring", "mirrored": "scoring",
    "Resolution": "resolution", "image_resolution": "resolution", "RESOLVE_PX": "resolution",
}

__all__ = ["KINDS", "HazardParams", "check_image", "to_uint8", *_LAZY]


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
