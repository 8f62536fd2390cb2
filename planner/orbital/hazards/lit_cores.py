"""Step 4c of detection: a small fresh crater's lit far wall inside a larger lit part.

The steep-wall test (``steep``) reads a bright part as a whole, by its ``1 - dark_quantile``
level. Under a low sun MSER's bright level sets spread over the lit slopes of the plain around
a crater of 2-3 px, and that level is then the slopes', not the wall's. On the built-in scene
(1280 m crop, seed 0) under a 20 deg sun this lost about 60 of the 203 fresh craters of
2-3 m: none of them shows a shadow at 1 m/px (a 2.5 m bowl's is about 1.4 m long, its rim
crest under a pixel), but each one's lit far wall reaches the image's ceiling while its part's
level implies a 14 deg slope (median).

A bright part's *core* is its cells whose own brightness implies a wall tilted toward the sun
by ``max_slope_deg`` or more: photoclinometry cell by cell with the detector's photometric
function (lunar-Lambert by default; McEwen 1991, Icarus 92, 298-311; the inversion is
``planner.orbital.sun``), and at least the image's ``lone_bright_quantile`` brightness (the
level the part test asks of a lone lit wall). A core of one hazard's size, from
``min_hazard_area_frac`` of the ``min_diameter_m`` disc (and ``min_hazard_px``) to
``lone_bright_max_frac`` such discs, is a steep lit wall and is kept; a larger one is a sunlit
slope of the plain, left to the part test.

Where it acts. Under a sun of ``lit_core_max_sun_deg`` (25 deg) and more, not at all: there
the plain's shading is weak, MSER's lit parts stay the size of their walls and the part test
finds the small craters (recall of the 2-3 m ones 0.93 at 30 deg), so a core is mostly
something else (on the default scene at 30 deg, 51 of the 241 marks the rule would add touch a
hazard; 2 of 3 of its marks do at 20 deg on the 1280 m crop). Under a low sun it limits itself:
a wall of ``max_slope_deg`` is 2.7 times as bright as the plain under a 10 deg sun, above an
8-bit image's ceiling (the built-in scene's plain sits at 111 of 255), so almost no core
forms there (recall on that crop at 10 deg: 0.561 without the rule, 0.563 with it).
Degraded bowls, whose walls stay under about 20 deg, rarely reach the level under a 20 deg sun
(1.75 times the plain: 1 % of the scene's 2-4 m degraded craters reach 1.74, 90 % of the fresh
ones 1.8).

Units: brightness is direct light relative to the plain (``steep.PartMeasures``); areas in
pixels, from metres with the image's ``mpp``.
"""

from __future__ import annotations

import cv2
import numpy as np

from planner.orbital.hazards.params import HazardParams
from planner.orbital.hazards.steep import PartMeasures
from planner.orbital.sun import brightness_of_tilt


def steep_lit_cores(m: PartMeasures, bright: np.ndarray, mpp: float, p: HazardParams,
                    elev_deg: float) -> np.ndarray:
    """The cells (bool, the image's shape) of the compact cores of the ``bright`` parts that
    imply a sun-facing wall of ``max_slope_deg`` or more under a sun of ``elev_deg`` deg; none
    under a sun of ``lit_core_max_sun_deg`` or more."""
    out = np.zeros(bright.shape, bool)
    if elev_deg >= p.lit_core_max_sun_deg or not bright.any():
        return out
    # The brightness a facet tilted max_slope_deg toward the sun gives, and at least the
    # image's ceiling (the plain's own lit slopes brighten as the sun sinks).
    level = max(float(brightness_of_tilt(np.array(p.max_slope_deg), elev_deg, p.photometry)),
                m.bright_ceiling)
    lit = m.bright_direct >= level
    core = np.zeros(bright.shape, np.uint8)
    core[m.bright_rows[lit], m.bright_cols[lit]] = 1
    _, lab, stat, _ = cv2.connectedComponentsWithStats(core, connectivity=8, ltype=cv2.CV_32S)
    disc_px = np.pi * (p.min_diameter_m / 2.0 / mpp) ** 2
    area = stat[:, cv2.CC_STAT_AREA]
    compact = ((area >= max(p.min_hazard_area_frac * disc_px, p.min_hazard_px))
               & (area <= p.lone_bright_max_frac * disc_px))
    compact[0] = False
    return compact[lab]
