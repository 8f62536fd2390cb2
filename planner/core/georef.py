"""Where an image lies on its body: the map CRS (when the file names one) and the affine
transform from pixels to map coordinates (``GeoRef``).

Conventions. The transform is GDAL's: ``x = a * u + b * v + c``, ``y = d * u + e * v + f`` for
``(u, v)`` the pixel *corner* coordinates (the top-left corner of the image is ``(0, 0)``). The
project's pixel frame puts cell centres on integers (``planner.core.frames``), so the map
coordinate of cell ``(col, row)`` is the transform at ``(col + 0.5, row + 0.5)``.

An image without georeference (a PNG and ``--mpp``) gets ``GeoRef.site``: map coordinates *are*
the site metres (x east, y north, origin at the image centre) and there is no CRS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.core.errors import InputError


@dataclass(frozen=True)
class GeoRef:
    """A map CRS (``crs_wkt``, None when unknown) and the pixel-corner-to-map transform
    ``(a, b, c, d, e, f)`` (GDAL order, map units: metres for a projected CRS).
    ``authority``: e.g. ``"IAU_2015:30110"`` where the CRS has one."""

    transform: tuple[float, float, float, float, float, float]
    crs_wkt: str | None = None
    authority: str | None = None

    def __post_init__(self) -> None:
        t = tuple(float(v) for v in self.transform)
        if len(t) != 6 or not all(math.isfinite(v) for v in t):
            raise InputError(f"georeference: transform must be 6 finite numbers, got "
                             f"{self.transform!r}")
        if abs(t[0] * t[4] - t[1] * t[3]) == 0.0:
            raise InputError(f"georeference: transform {t} is singular")
        object.__setattr__(self, "transform", t)

    @classmethod
    def site(cls, shape: tuple[int, int], mpp: float) -> GeoRef:
        """Site metres as map coordinates (no CRS): the image centre at (0, 0), north up."""
        rows, cols = int(shape[0]), int(shape[1])
        return cls((float(mpp), 0.0, -cols * mpp / 2.0, 0.0, -float(mpp), rows * mpp / 2.0))

    @property
    def has_crs(self) -> bool:
        return self.crs_wkt is not None

    @property
    def pixel_size(self) -> tuple[float, float]:
        """Ground size of a pixel along its columns and rows (map units)."""
        a, b, _, d, e, _ = self.transform
        return math.hypot(a, d), math.hypot(b, e)

    @property
    def north_up(self) -> bool:
        """No rotation and rows run south (the project's pixel frame assumes it)."""
        a, b, _, d, e, _ = self.transform
        return b == 0.0 and d == 0.0 and a > 0.0 and e < 0.0

    def px_to_map(self, colrow: np.ndarray) -> np.ndarray:
        """``(..., 2)`` pixel ``(col, row)`` (centres on integers) -> map ``(x, y)``."""
        p = np.asarray(colrow, dtype=np.float64)
        a, b, c, d, e, f = self.transform
        u, v = p[..., 0] + 0.5, p[..., 1] + 0.5
        return np.stack([a * u + b * v + c, d * u + e * v + f], axis=-1)

    def map_to_px(self, xy: np.ndarray) -> np.ndarray:
        """``(..., 2)`` map ``(x, y)`` -> fractional pixel ``(col, row)``."""
        q = np.asarray(xy, dtype=np.float64)
        a, b, c, d, e, f = self.transform
        det = a * e - b * d
        x, y = q[..., 0] - c, q[..., 1] - f
        u = (e * x - b * y) / det
        v = (-d * x + a * y) / det
        return np.stack([u - 0.5, v - 0.5], axis=-1)

    def bounds(self, shape: tuple[int, int]) -> tuple[float, float, float, float]:
        """Map ``(xmin, ymin, xmax, ymax)`` of the outer pixel edges of a ``shape`` raster."""
        rows, cols = int(shape[0]), int(shape[1])
        corners = self.px_to_map(np.array([[-0.5, -0.5], [cols - 0.5, -0.5],
                                           [-0.5, rows - 0.5], [cols - 0.5, rows - 0.5]]))
        return (float(corners[:, 0].min()), float(corners[:, 1].min()),
                float(corners[:, 0].max()), float(corners[:, 1].max()))

    def to_dict(self) -> dict:
        """JSON form: the CRS (WKT and authority, or null) and the transform."""
        return {"crs_wkt": self.crs_wkt, "crs_authority": self.authority,
                "transform_gdal": list(self.transform),
                "pixel_convention": "transform maps pixel corners; cell (col, row) centre at "
                                    "(col + 0.5, row + 0.5)"}
