"""Illumination: the sun of an orbital image, and the photometry shared by the renderer (the
simulator's truth) and the planner's estimates (hazard shading, photoclinometry).

Conventions (one place for them): azimuths are degrees clockwise from north (image up), the
direction *toward* the sun, so shadows fall on the opposite side; elevation is degrees above
the horizon (90 minus the incidence angle of an LROC or HiRISE label). In the image's pixel
axes ``(col, row)`` north is row decreasing.

The photometric functions are one copy, so that an inversion uses the very model the image was
made with (McEwen 1996, lunar-Lambert).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.core.errors import InputError

# The built-in scene's sun: a morning sun at Lacus Mortis (45 N) near equinox stands at about
# 30 deg elevation and azimuth 125 deg (east-south-east), so shadows point west-north-west.
DEFAULT_SUN_ELEVATION_DEG = 30.0
DEFAULT_SUN_AZIMUTH_DEG = 125.0


def _is_number(v: object) -> bool:
    return not isinstance(v, bool) and isinstance(v, int | float | np.integer | np.floating)


@dataclass(frozen=True)
class Illumination:
    """The sun of an image; ``None`` where it is unknown (hazard detection then skips its
    steep-wall test, or estimates the azimuth from the shading). Elevation in (0, 90] deg;
    the azimuth is kept modulo 360."""

    sun_elevation_deg: float | None = None
    sun_azimuth_deg: float | None = None

    def __post_init__(self) -> None:
        e, a = self.sun_elevation_deg, self.sun_azimuth_deg
        if e is not None:
            if not _is_number(e) or not (math.isfinite(e) and 0.0 < e <= 90.0):
                raise InputError(f"illumination: sun_elevation_deg must be a number in (0, 90] "
                                 f"deg or unknown, got {e!r}")
            object.__setattr__(self, "sun_elevation_deg", float(e))
        if a is not None:
            if not _is_number(a) or not math.isfinite(a):
                raise InputError(f"illumination: sun_azimuth_deg must be a finite angle in deg "
                                 f"or unknown, got {a!r}")
            object.__setattr__(self, "sun_azimuth_deg", float(a) % 360.0)

    @classmethod
    def default_scene(cls) -> Illumination:
        """The built-in scene's sun (``DEFAULT_SUN_ELEVATION_DEG``, ``DEFAULT_SUN_AZIMUTH_DEG``)."""
        return cls(DEFAULT_SUN_ELEVATION_DEG, DEFAULT_SUN_AZIMUTH_DEG)

    def filled_from(self, other: Illumination) -> Illumination:
        """Each angle of this sun, else ``other``'s (a command line over an image's label)."""
        return Illumination(
            other.sun_elevation_deg if self.sun_elevation_deg is None else self.sun_elevation_deg,
            other.sun_azimuth_deg if self.sun_azimuth_deg is None else self.sun_azimuth_deg)

    @property
    def known(self) -> bool:
        """Both angles given."""
        return self.sun_elevation_deg is not None and self.sun_azimuth_deg is not None

    def sun_enu(self) -> np.ndarray:
        """Unit vector toward the sun in site ENU (x east, y north, z up); needs both angles."""
        if not self.known:
            raise InputError("illumination: the sun vector needs both elevation and azimuth")
        return sun_enu(float(self.sun_elevation_deg), float(self.sun_azimuth_deg))

    def to_dict(self) -> dict[str, float | None]:
        return {"sun_elevation_deg": self.sun_elevation_deg,
                "sun_azimuth_deg": self.sun_azimuth_deg}


def direction_px(azimuth_deg: float) -> np.ndarray:
    """Unit vector ``(dcol, drow)`` of an azimuth (clockwise from north) in image axes."""
    a = np.deg2rad(azimuth_deg)
    return np.array([np.sin(a), -np.cos(a)])


def sun_enu(sun_elevation_deg: float, sun_azimuth_deg: float) -> np.ndarray:
    """Unit vector toward the sun in site ENU (x east, y north, z up)."""
    e, az = np.radians(sun_elevation_deg), np.radians(sun_azimuth_deg)
    return np.array([np.sin(az) * np.cos(e), np.cos(az) * np.cos(e), np.sin(e)])


def sweep_frame(shape: tuple[int, int], azimuth_deg: float, *, away: bool = False,
                pad_px: int = 0) -> tuple[np.ndarray, tuple[int, int]]:
    """The sweep frame of an azimuth: the affine map (2 x 3, for ``cv2.warpAffine``) from
    pixel ``(col, row)`` to a grid whose +col axis points along ``azimuth_deg`` (``away``:
    the opposite way, e.g. away from the sun, so a row read left to right crosses a crater's
    shadow, then its lit far wall), and the ``(width, height)`` that holds the whole rotated
    grid plus ``pad_px`` cells on each side.

    Row-wise sweeps in this frame (cast shadows, shadow lengths, shape from shading) are
    linear in the number of pixels."""
    dx, dy = direction_px(azimuth_deg)
    if away:
        dx, dy = -dx, -dy
    rot = np.array([[dx, dy], [-dy, dx]])
    rows, cols = shape
    corners = np.array([[0, 0], [cols - 1, 0], [0, rows - 1], [cols - 1, rows - 1]], float)
    mapped = corners @ rot.T
    lo = np.floor(mapped.min(axis=0)) - pad_px
    size = np.ceil(mapped.max(axis=0) - lo).astype(int) + 1 + pad_px
    return np.hstack([rot, -lo[:, None]]), (int(size[0]), int(size[1]))


def lunar_lambert_L(phase_deg: float) -> float:
    """McEwen's limb-darkening weight ``L(alpha)`` (1 = pure Lommel-Seeliger at zero phase)."""
    a = float(phase_deg)
    return float(np.clip(1.0 - 0.019 * a + 2.42e-4 * a**2 - 1.46e-6 * a**3, 0.0, 1.0))


def reflectance(mu0: np.ndarray, mu: np.ndarray, photometry: str, big_l: float) -> np.ndarray:
    """Reflectance for incidence cosine ``mu0`` and emission cosine ``mu``: ``"lambert"`` or
    lunar-Lambert with weight ``big_l`` (see ``lunar_lambert_L``)."""
    mu0 = np.clip(mu0, 0.0, None)
    if photometry == "lambert":
        return mu0
    mu = np.clip(mu, 1e-6, None)
    return 2.0 * big_l * mu0 / (mu0 + mu) + (1.0 - big_l) * mu0
