"""Step 4b of detection: a kept feature's mark is its shape (see ``planner.orbital.hazards``).

A shadowed dark part is MSER's level set around a cast shadow: on a dense, low-sun field it
spreads over the dim walls and the plain between neighbouring shadows. Its hazard is the
shadow and the wall right beside it, so its cells farther than ``shadow_reach_px`` from its
own shadow are dropped. A lit part kept only for the dark part beside it (pairing) keeps its
cells within ``lit_reach_px`` of that dark part: the lit wall, not a lit slope beyond it.
"""

from __future__ import annotations

import cv2
import numpy as np

from planner.orbital.hazards.params import HazardParams
from planner.orbital.hazards.steep import PartMeasures


def trim_to_shadows(m: PartMeasures, dark: np.ndarray, bright: np.ndarray,
                    p: HazardParams, keep_bright: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The kept ``dark`` and ``bright`` masks with each shadowed dark part cut to its shadow
    and ``shadow_reach_px`` around it, and each bright cell farther than ``lit_reach_px``
    from the kept dark cells dropped unless its part was kept on its own (``keep_bright``,
    per bright part, from ``steep_parts``)."""
    shadow = (m.slab > 0) & dark
    if not shadow.any():
        return dark, bright
    # Distance (px) of every cell to the nearest shadow cell.
    dist = cv2.distanceTransform(np.where(shadow, 0, 255).astype(np.uint8), cv2.DIST_L2, 3)
    shadowed = m.shadowed(p.min_shadow_px)
    shadowed[0] = False
    in_shadowed = shadowed[m.dlab] & dark
    dark = dark & ~(in_shadowed & (dist > p.shadow_reach_px))
    # A lit wall kept for its dark neighbour (not on its own) reaches lit_reach_px from it.
    near = cv2.distanceTransform(np.where(dark, 0, 255).astype(np.uint8), cv2.DIST_L2, 3)
    joined = ~keep_bright[m.blab] & bright
    bright = bright & ~(joined & (near > p.lit_reach_px))
    return dark, bright
