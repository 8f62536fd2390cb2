"""The site map: the orbital stages' product (hazards and the target pit on the image grid) that
every later stage plans on. Made by detection (``detect_site``: MSER hazards and the pit from
the image, with the sun given or estimated and the image's resolution checked) or from a
caller's own masks (``site_from_masks``: the truth, a perfect or another detector), so a study
can swap the detector without copying the stages after it."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.core.illumination import Illumination
from planner.core.raster import to_uint8
from planner.orbital.hazards import HazardMap, HazardParams, detect_hazards, hazard_map_from_mask
from planner.orbital.hazards.resolution import Resolution, image_resolution
from planner.orbital.pit import Pit, PitParams, find_pit, pit_from_mask
from planner.orbital.sun import SOURCES, SunEstimate

Log = Callable[[str], None]


@contextmanager
def stage(timings: dict[str, float], name: str, log: Log | None) -> Iterator[None]:
    """Time a planning stage into ``timings[name]`` (seconds) and log it when it succeeds."""
    t0 = time.perf_counter()
    yield
    timings[name] = time.perf_counter() - t0
    if log:
        log(f"  {name:<12} {timings[name]:7.3f} s")


@dataclass(frozen=True)
class SiteMap:
    """Hazards and the pit of one site on its image grid ``frame``.

    ``occupancy`` is the workspace ``W`` (bool, True = obstacle: hazards or pit).
    ``illumination`` is the image's sun as given (its metadata; None where unknown); ``sun`` is
    the sun detection used, each angle given or estimated from the image (None for masks).
    ``resolution`` is the smallest hazard the image resolves against the mission's hazard size
    (None for masks). ``source`` names the image or the masks; ``timings_s`` holds the orbital
    stages' times.
    """

    frame: GridFrame
    hazards: HazardMap
    pit: Pit
    occupancy: np.ndarray
    illumination: Illumination
    source: str
    timings_s: dict[str, float] = field(default_factory=dict)
    sun: SunEstimate | None = None
    resolution: Resolution | None = None

    @property
    def detected(self) -> bool:
        """True when the hazards came from detection (they carry its settings)."""
        return self.hazards.params is not None

    @property
    def sun_used(self) -> Illumination:
        """The sun the site was detected under: given or estimated (``sun``), else as given."""
        if self.sun is None:
            return self.illumination
        return Illumination(self.sun.sun_elevation_deg, self.sun.sun_azimuth_deg)

    def record(self) -> dict:
        """What the image could and could not tell, for plan.json: the sun detection used and
        where each angle came from, and the image's resolution."""
        return {"sun": None if self.sun is None else self.sun.to_dict(),
                "resolution": None if self.resolution is None else self.resolution.to_dict()}


def _check_image(image: np.ndarray, mpp: float) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim != 2 or img.size == 0:
        raise InputError(f"image must be a non-empty 2-D grayscale array, got shape {img.shape}")
    if not (isinstance(mpp, int | float | np.integer | np.floating) and np.isfinite(mpp)
            and mpp > 0):
        raise InputError(f"mpp must be a finite number > 0 metres per pixel, got {mpp!r}")
    return img


def detect_site(image: np.ndarray, mpp: float, illumination: Illumination | None = None,
                params: HazardParams | None = None, *, pit: PitParams | None = None,
                allow_unresolved: bool = False,
                pit_center_px: tuple[float, float] | None = None, log: Log | None = None,
                source: str = "array") -> SiteMap:
    """The orbital stages on an image: MSER hazards, then the pit and its rim.

    ``image`` is 2-D uint8/uint16 (row 0 north), ``mpp`` metres per pixel. ``illumination``
    is the image's sun (its metadata, e.g. LROC's incidence angle, or a sidecar JSON read by
    ``planner.core.raster.load_image``); when given it replaces the sun in ``params``, when
    None ``params``' own sun is the illumination. Either angle left unknown is estimated from
    the image's shadows and shading (``planner.orbital.sun``); ``SiteMap.sun`` says which.
    With the elevation, detection keeps only features whose shading or shadow implies a
    steep wall. ``pit`` bounds the target's size (``planner.orbital.pit_params``);
    ``pit_center_px`` is an optional ``(col, row)`` hint.

    An image whose pixels cannot show hazards of ``params.min_diameter_m``
    (``planner.orbital.hazards.resolution``) is refused with an ``InputError`` unless
    ``allow_unresolved``; the site map records the resolution either way. Raises
    ``InputError`` for a bad image or no pit.
    """
    img = _check_image(image, mpp)
    frame = GridFrame((img.shape[0], img.shape[1]), float(mpp))
    if pit_center_px is not None and not frame.contains_px(np.asarray(pit_center_px, float)):
        raise InputError(f"--pit-center {pit_center_px[0]:g},{pit_center_px[1]:g} px is outside "
                         f"the {frame.cols} x {frame.rows} image; give (col,row) inside it")
    p = params or HazardParams()
    p.validate()
    resolution = image_resolution(frame.mpp, p.min_diameter_m)
    if not resolution.resolved:
        if not allow_unresolved:
            raise InputError(f"{resolution.message()}: a plan on it would not see them; use a "
                             f"finer image, or go on knowing it (allow_unresolved, "
                             f"--allow-unresolved)")
        if log:
            log(f"  warning: {resolution.message()}; going on as told (allow_unresolved)")
    if illumination is None:
        illumination = Illumination(p.sun_elevation_deg, p.sun_azimuth_deg)
    else:
        p = dataclasses.replace(p, sun_elevation_deg=illumination.sun_elevation_deg,
                                sun_azimuth_deg=illumination.sun_azimuth_deg)
    img8 = to_uint8(img, p.stretch_percentiles)
    t: dict[str, float] = {}
    # The pit first: it is the target, not a hazard, and its own shadow and walls are left
    # out of the hazard map (they would grow a margin over the rim goals).
    with stage(t, "pit", log):
        found = find_pit(img8, frame.mpp, center_px=pit_center_px, params=pit)
    with stage(t, "hazards", log):
        hz = detect_hazards(img8, frame.mpp, p, exclude=found.mask)
        occupancy = hz.occupancy | found.mask
    if log and hz.sun is not None and hz.sun.estimated:
        log(f"  sun          {_sun_line(hz.sun)}")
    return SiteMap(frame, hz, found, occupancy, illumination, source, t, hz.sun, resolution)


def _sun_line(sun: SunEstimate) -> str:
    def angle(v: float | None, src: str) -> str:
        return "unknown" if v is None else f"{v:.1f} deg ({src})"

    return (f"elevation {angle(sun.sun_elevation_deg, sun.elevation_source)}, azimuth "
            f"{angle(sun.sun_azimuth_deg, sun.azimuth_source)}")


def _mask(name: str, mask: np.ndarray, frame: GridFrame) -> np.ndarray:
    m = np.asarray(mask)
    if m.shape != frame.shape or not (m.dtype == bool or np.issubdtype(m.dtype, np.integer)):
        raise InputError(f"{name}: expected a boolean mask of the frame's shape {frame.shape}, "
                         f"got {m.dtype} array of shape {m.shape}")
    return m.astype(bool)


def site_from_masks(frame: GridFrame, hazard_mask: np.ndarray, pit_mask: np.ndarray, *,
                    source: str, illumination: Illumination | None = None,
                    pit_method: str = "mask") -> SiteMap:
    """A site from a caller's own hazard and pit masks (True = hazard / pit) on ``frame``:
    the hazards' regions are the mask's 8-connected components, the pit's outline and rim come
    from its mask (``pit_from_mask``). ``source`` says what the masks are (e.g. "truth")."""
    if not isinstance(frame, GridFrame):
        raise InputError(f"frame: expected a GridFrame, got {type(frame).__name__}")
    hz_mask = _mask("hazard mask", hazard_mask, frame)
    pit_m = _mask("pit mask", pit_mask, frame)
    illumination = illumination or Illumination()
    t: dict[str, float] = {}
    with stage(t, "hazards", None):
        hz = hazard_map_from_mask(hz_mask, frame.mpp,
                                  sun_elevation_deg=illumination.sun_elevation_deg,
                                  sun_azimuth_deg=illumination.sun_azimuth_deg)
    with stage(t, "pit", None):
        pit = pit_from_mask(pit_m, frame.mpp, pit_method)
    return SiteMap(frame, hz, pit, hz.occupancy | pit.mask, illumination, str(source), t)


def site_record(doc: object, fail: Callable[[str, str], Exception]
                ) -> tuple[SunEstimate | None, Resolution | None]:
    """The sun and resolution of a ``SiteMap.record()`` read back (plan.json's ``site``; None
    or absent in plans written before it). ``fail(field, what)`` makes the error to raise."""
    if doc is None:
        return None, None
    if not isinstance(doc, dict):
        raise fail("site", "expected an object or null")
    sun = res = None
    s = doc.get("sun")
    if s is not None:
        try:
            sun = SunEstimate(**s)
            if (sun.elevation_source not in SOURCES or sun.azimuth_source not in SOURCES
                    or any(v is not None and not (isinstance(v, int | float)
                                                  and np.isfinite(v))
                           for v in (sun.sun_elevation_deg, sun.sun_azimuth_deg))):
                raise TypeError
        except TypeError:
            raise fail("site.sun", f"expected the sun detection used, got {s!r}"[:200]) from None
    r = doc.get("resolution")
    if r is not None:
        try:
            res = image_resolution(r["mpp"], r["hazard_size_m"])
            if abs(res.smallest_hazard_m - r["smallest_hazard_m"]) > 1e-9 * res.mpp:
                raise ValueError
        except (TypeError, KeyError, ValueError, InputError):
            raise fail("site.resolution", f"expected the image's resolution, got {r!r}"[:200]
                       ) from None
    return sun, res
