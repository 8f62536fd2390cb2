"""Where the planner's elevation comes from (``Terrain``): an orbital DTM the user gives
(``--dem FILE``, read by ``planner.orbital.dem.read_dem``; the built-in scene writes one made
like an LROC NAC stereo DTM), or, without one, photoclinometry on the image itself, which the
plan then says it used and how far to trust it.

A stereo DTM is true at long wavelengths but smooth below its effective resolution (a 10 m
crater's 25 deg wall reads ~13 deg); photoclinometry is sharp at the image's pixel but blind
to slopes across the sun and to long wavelengths. ``refine_with_shading`` keeps each where it
is good: the DTM below ``split_m`` (a Gaussian low-pass) plus the photoclinometric relief above
it (the complementary high-pass), the idea of refining stereo DTMs by shape from shading (Kirk
et al. 2003, ISPRS WG IV/9 "photoclinometry with stereo control"; Alexandrov & Beyer 2018,
Earth and Space Science 5, "sfs" in the Ames Stereo Pipeline).

Trust (``bench/bench_terrain.py``: slope over a 3 m footprint on the 1 m grid against the
truth of the built-in default scene, more than 150 m from the pit, sun el 30 az 125): slope
error RMS ``DTM_SLOPE_RMS_DEG`` for the scene's orbital DTM (2 m posts, 6 m effective
resolution, 0.25 m noise), ``PC_SLOPE_RMS_DEG`` for photoclinometry alone and
``REFINED_SLOPE_RMS_DEG`` for the DTM refined by it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.core.illumination import Illumination
from planner.orbital.dem import describe_source, fit_to_grid, read_dem

if TYPE_CHECKING:
    from planner.core.georef import GeoRef

KINDS = ("dem", "photoclinometry", "dem+photoclinometry")
# Measured slope errors (see the module doc); quoted in every plan made on such terrain.
DTM_SLOPE_RMS_DEG = 3.8
PC_SLOPE_RMS_DEG = 3.5
REFINED_SLOPE_RMS_DEG = 2.2


@dataclass(frozen=True)
class Terrain:
    """An elevation estimate on the planner's image grid: ``elevation_m`` float32 of
    ``frame.shape``; ``kind`` one of ``KINDS``; ``source`` what it is (a file, a product, the
    sun the image was shaded by); ``trust`` one line on how far its slopes can be trusted."""

    elevation_m: np.ndarray
    frame: GridFrame
    kind: str
    source: str
    trust: str

    def __post_init__(self) -> None:
        z = np.asarray(self.elevation_m, dtype=np.float32)
        if z.shape != self.frame.shape:
            raise InputError(f"terrain: elevation of shape {z.shape} is not on the image grid "
                             f"{self.frame.shape}")
        if not np.isfinite(z).all():
            raise InputError("terrain: elevation holds non-finite values")
        if self.kind not in KINDS:
            raise InputError(f"terrain kind must be one of {KINDS}, got {self.kind!r}")
        object.__setattr__(self, "elevation_m", np.ascontiguousarray(z))

    def describe(self) -> str:
        return f"{self.source}; {self.trust}"


def terrain_from_dem(elevation_m: np.ndarray, dem_mpp: float, frame: GridFrame,
                     source: str = "dem") -> Terrain:
    """A co-registered elevation grid (``dem_mpp`` m posts, the image's extent) as the
    planner's terrain on ``frame`` (resampled when the posts differ from the pixels)."""
    z = np.asarray(elevation_m, dtype=np.float32)
    if z.ndim != 2 or not (math.isfinite(dem_mpp) and dem_mpp > 0):
        raise InputError(f"terrain {source}: expected a 2-D elevation grid with a pixel scale "
                         f"> 0, got shape {z.shape} at {dem_mpp} m")
    on = fit_to_grid(z, dem_mpp, frame.shape, frame.mpp)
    if on is None:
        raise InputError(f"terrain {source}: {z.shape[1]} x {z.shape[0]} at {dem_mpp:g} m does "
                         f"not cover the image's {frame.cols} x {frame.rows} at {frame.mpp:g} m")
    return Terrain(on, frame, "dem", source,
                   f"a stereo DTM like the built-in one reads slopes to ~{DTM_SLOPE_RMS_DEG:g} "
                   f"deg RMS at the rover's scale, under-reading walls narrower than its "
                   f"resolution")


def load_terrain(path: str | Path, frame: GridFrame, georef: GeoRef | None = None) -> Terrain:
    """The planner's terrain from a co-registered DTM (``--dem FILE``), placed on the image by
    ``georef`` when the image has one (``planner.orbital.dem.read_dem``)."""
    dem = read_dem(path, frame.shape, frame.mpp, georef)
    return terrain_from_dem(dem.elevation_m, frame.mpp, frame,
                            describe_source("dem", path=path, note=dem.note))


def terrain_from_image(image: np.ndarray, frame: GridFrame,
                       illumination: Illumination) -> Terrain:
    """Photoclinometry on the image itself (no DTM given): needs the sun's elevation and
    azimuth. Raises ``InputError`` when either is unknown."""
    from planner.orbital.photoclinometry import photoclinometry

    e, a = illumination.sun_elevation_deg, illumination.sun_azimuth_deg
    if e is None or a is None:
        raise InputError("terrain: photoclinometry needs the sun elevation and azimuth of the "
                         "image; give them ([illumination]) or a DTM (--dem)")
    z = photoclinometry(image, frame.mpp, e, a)
    return Terrain(z, frame, "photoclinometry",
                   f"photoclinometry from the image (sun el {e:g} deg, az {a:g} deg)",
                   f"slopes only to ~{PC_SLOPE_RMS_DEG:g} deg RMS on the built-in scene, none "
                   f"across the sun; give a DTM (--dem) to plan on measured terrain")


def _gaussian(z: np.ndarray, sigma_px: float) -> np.ndarray:
    import cv2

    return cv2.GaussianBlur(np.asarray(z, np.float32), (0, 0), sigmaX=float(sigma_px),
                            borderType=cv2.BORDER_REFLECT)


# The refinement is local (the relief below split_m): a window is shaded with this many split
# lengths of margin, so its edges (where the photoclinometric integration is least sure) are
# left out.
WINDOW_PAD_SPLITS = 12


def refine_with_shading(dem: Terrain, image: np.ndarray, illumination: Illumination,
                        split_m: float,
                        window_px: tuple[int, int, int, int] | None = None) -> Terrain:
    """The DTM ``dem`` below ``split_m`` (Gaussian sigma) plus photoclinometry's relief above
    it (module doc), over ``window_px = (r0, r1, c0, c1)`` of the grid (None: all of it; the
    DTM as it is outside). Raises ``InputError`` when the sun is not known."""
    if dem.kind != "dem":
        raise InputError(f"terrain: only a DTM is refined by shading, got {dem.kind!r}")
    if not (math.isfinite(split_m) and split_m > 0):
        raise InputError(f"terrain: refine split must be > 0 m, got {split_m}")
    rows, cols = dem.frame.shape
    r0, r1, c0, c1 = window_px if window_px is not None else (0, rows, 0, cols)
    pad = math.ceil(WINDOW_PAD_SPLITS * split_m / dem.frame.mpp) if window_px else 0
    a0, a1, b0, b1 = max(r0 - pad, 0), min(r1 + pad, rows), max(c0 - pad, 0), min(c1 + pad, cols)
    if a1 - a0 < 2 or b1 - b0 < 2:
        raise InputError(f"terrain: refine window {window_px} misses the {rows} x {cols} grid")
    crop = dem.frame.crop(a0, a1, b0, b1)
    pc = terrain_from_image(np.asarray(image)[a0:a1, b0:b1], crop, illumination)
    sigma = split_m / dem.frame.mpp
    z = dem.elevation_m.copy()
    fine = pc.elevation_m - _gaussian(pc.elevation_m, sigma)
    coarse = _gaussian(dem.elevation_m[a0:a1, b0:b1], sigma)
    # The refined surface inside the window, the DTM beyond it, blended over the inner half of
    # the margin (so no seam becomes a slope, and the shaded crop's own edges are unused).
    inside = np.zeros((a1 - a0, b1 - b0), np.uint8)
    inside[r0 - a0:r1 - a0, c0 - b0:c1 - b0] = 1
    blend = inside.astype(np.float32)
    if pad:
        import cv2

        d = cv2.distanceTransform(1 - inside, cv2.DIST_L2, 3)
        blend = np.clip(1.0 - d / (pad / 2.0), 0.0, 1.0).astype(np.float32)
    z[a0:a1, b0:b1] = (1.0 - blend) * z[a0:a1, b0:b1] + blend * (coarse + fine)
    e, a = illumination.sun_elevation_deg, illumination.sun_azimuth_deg
    return Terrain(z, dem.frame, "dem+photoclinometry",
                   f"{dem.source}, refined below {split_m:g} m by photoclinometry (sun el "
                   f"{e:g} deg, az {a:g} deg)",
                   f"slopes to ~{REFINED_SLOPE_RMS_DEG:g} deg RMS at the rover's scale on the "
                   f"built-in scene (the DTM alone ~{DTM_SLOPE_RMS_DEG:g})")
