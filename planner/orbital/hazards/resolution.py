"""What an image cannot show: the smallest hazard its pixel scale resolves.

A pixel grid samples the ground at one value per pixel, so it carries spatial periods of two
pixels and more (the sampling theorem). A crater shows as a crater only when its shadowed and
its lit half each fill a pixel, i.e. when it spans at least ``RESOLVE_PX`` = 2 pixels; a
smaller one blends into a single pixel a shade off the plain, indistinguishable from texture,
and a rock of less than a pixel is not seen at all. On the built-in scene at 1 m/px the 2-3 m
fresh craters (2-3 pixels) are found about as well as larger ones under a sun of 30 deg and
more (``docs/detection.md``), so two pixels is where detection starts, not a margin on top.

So an image of ``mpp`` metres per pixel resolves hazards of ``RESOLVE_PX * mpp`` and more: at
12.5 m/px, 25 m; a 2 m hazard and a 1 m rover are a fraction of a pixel there, and a plan on
such a map says nothing about them. ``image_resolution`` compares that with the mission's hazard
size (``HazardParams.min_diameter_m``); ``planner.site.detect_site`` refuses an unresolved
image unless told to go on, and the site map and plan.json record it either way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from planner.core.errors import InputError

RESOLVE_PX = 2


@dataclass(frozen=True)
class Resolution:
    """The smallest hazard an image of ``mpp`` m/px resolves against the mission's hazard size
    (both in metres)."""

    mpp: float
    smallest_hazard_m: float
    hazard_size_m: float
    pixels: int = RESOLVE_PX

    @property
    def resolved(self) -> bool:
        """True when hazards of the mission's size span at least ``pixels`` pixels."""
        return self.smallest_hazard_m <= self.hazard_size_m * (1.0 + 1e-9)

    def message(self) -> str:
        """One line saying what the image can and cannot show."""
        verdict = ("resolves" if self.resolved else "cannot show")
        return (f"the image at {self.mpp:g} m/px resolves hazards of {self.smallest_hazard_m:g} m "
                f"and more ({self.pixels} pixels); it {verdict} the mission's "
                f"{self.hazard_size_m:g} m hazards (hazards.min_diameter_m)")

    def to_dict(self) -> dict[str, float | int | bool]:
        return {"mpp": self.mpp, "smallest_hazard_m": self.smallest_hazard_m,
                "hazard_size_m": self.hazard_size_m, "pixels": self.pixels,
                "resolved": self.resolved}


def image_resolution(mpp: float, hazard_size_m: float) -> Resolution:
    """The :class:`Resolution` of an image of ``mpp`` m/px for hazards of ``hazard_size_m``."""
    for name, v in (("mpp", mpp), ("hazard size", hazard_size_m)):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
            raise InputError(f"{name} must be a finite number > 0 m, got {v!r}")
    return Resolution(float(mpp), RESOLVE_PX * float(mpp), float(hazard_size_m))
