"""Pit search settings (``PitParams``), apart from the finder so that reading a mission config
(its ``[pit]`` section) does not load OpenCV."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from planner.core.errors import InputError


@dataclass(frozen=True)
class PitParams:
    """Pit search settings; sizes in metres, except ``min_diameter_px``.

    The target's size bounds are ``min_diameter_m``-``max_diameter_m`` (lunar pits are 10-150 m
    across; the built-in scene's is about 100 m) and at least ``min_diameter_px`` pixels: a
    pit is planned on by its outline, its rim and a ring of goal sites a stand-off back from
    the edge, and a dark spot of a few pixels shows none of them (at 12.5 m/px a 12-pixel spot
    is any small crater's shadow). ``min_diameter(mpp)`` is the bound that applies.
    """

    min_diameter_m: float = 30.0
    max_diameter_m: float = 300.0
    min_diameter_px: float = 20.0
    min_compactness: float = 0.25  # 4 pi A / P^2 of the filled dark region (disc = 1)
    blur_sigma_m: float = 1.5  # smooth away small-scale texture before the search
    mser_delta: int = 6
    open_frac: float = 0.1  # opening radius / region radius: cuts bridges to nearby shadows
    wall_band_frac: float = 0.15  # a lit wall lies within this x size of the shadow
    max_rim_edge_frac: float = 0.25  # hull edges longer than this x size are chords
    max_circle_rms: float = 0.12  # circle-fit residual / radius above which the hull is used
    max_center_offset_frac: float = 0.75  # a given centre may lie this far (x radius) outside

    def min_diameter(self, mpp: float) -> float:
        """The smallest pit (m) taken for the target in an image of ``mpp`` m/px."""
        return max(self.min_diameter_m, self.min_diameter_px * float(mpp))

    def validate(self) -> None:
        """Raise ``InputError`` naming the first setting out of range."""
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise InputError(f"pit params: {f.name} must be a finite number, got {v!r}")
        if not 0 < self.min_diameter_m < self.max_diameter_m:
            raise InputError(f"pit params: sizes must satisfy 0 < min_diameter_m < "
                             f"max_diameter_m, got {self.min_diameter_m} m, "
                             f"{self.max_diameter_m} m")
        if self.min_diameter_px < 1 or self.mser_delta < 1:
            raise InputError(f"pit params: min_diameter_px and mser_delta must be >= 1, got "
                             f"{self.min_diameter_px}, {self.mser_delta}")
        for name in ("min_compactness", "blur_sigma_m", "open_frac", "wall_band_frac",
                     "max_rim_edge_frac", "max_circle_rms", "max_center_offset_frac"):
            if getattr(self, name) < 0:
                raise InputError(f"pit params: {name} must be >= 0, got {getattr(self, name)}")
