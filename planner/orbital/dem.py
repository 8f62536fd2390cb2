"""Elevation models given with an orbital image, for simulating a plan made on a real image
(which has no scene truth), and the line the run report prints for the terrain it drove on.

``load_dem``: a co-registered elevation model the user gives (``--dem FILE``), a GeoTIFF like
an LROC NAC DTM (float32/float64/int16 metres, pixel scale in ``ModelPixelScaleTag`` 33550,
no-data in ``GDAL_NODATA`` 42113 or NaN; holes filled from their surroundings). It must cover
the image's grid: the same shape and pixel scale (within 1 %), or the same extent at another
scale (then resampled onto the image grid). The DEM is trusted to share the image's origin: a
GeoTIFF image read by ``planner.core.raster`` carries no tiepoint to compare with.

Without a DEM the terrain comes from the image itself (``planner.orbital.photoclinometry``).
``describe_source`` names the source for the report.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import scipy.ndimage

from planner.core.errors import InputError
from planner.core.raster import GEOTIFF_PIXEL_SCALE_TAG, MAX_PIXELS

GDAL_NODATA_TAG = 42113
MAX_MISSING_FRACTION = 0.20  # a DEM with more holes than this is refused
GRID_TOLERANCE = 0.01  # relative: shapes/scales/extents within 1 % count as equal
DEM_DTYPES = (np.float32, np.float64, np.int16)

SCENE_TERRAIN = "scene truth elevation"  # same words as sim.episode.SCENE_TERRAIN
SOURCE_KINDS = ("scene", "dem", "photoclinometry")


def _dem_error(path: Path, what: str) -> InputError:
    return InputError(f"--dem {path}: {what}")


def _read_geotiff(path: Path) -> tuple[np.ndarray, float, float | None]:
    """(raw array, pixel scale [m], no-data value or None) of a GeoTIFF elevation model."""
    import tifffile

    expected = "expected a GeoTIFF elevation model (float32/float64/int16 metres)"
    if not path.is_file():
        raise _dem_error(path, f"no such file; {expected}")
    try:
        with tifffile.TiffFile(path) as tif:
            if not tif.pages:
                raise _dem_error(path, f"TIFF has no image; {expected}")
            page = tif.pages[0]
            # The first series, not the page: a band-per-page file is a stack of pages.
            shape = tuple(int(s) for s in tif.series[0].shape)
            if len(shape) == 3 and 1 in (shape[0], shape[2]):  # one band, stored 3-D
                shape = shape[1:] if shape[0] == 1 else shape[:2]
            if len(shape) != 2:
                raise _dem_error(path, f"array shape {shape} is not a single-band raster; "
                                       f"{expected}")
            if shape[0] * shape[1] == 0 or shape[0] * shape[1] > MAX_PIXELS:
                raise _dem_error(path, f"{shape[1]} x {shape[0]} pixels is empty or over the "
                                       f"limit of {MAX_PIXELS:,}; crop it to the site")
            dtype = np.dtype(page.dtype)
            if dtype not in [np.dtype(d) for d in DEM_DTYPES]:
                raise _dem_error(path, f"sample type {dtype} not supported; {expected}")
            scale = page.tags.get(GEOTIFF_PIXEL_SCALE_TAG)
            if scale is None:
                raise _dem_error(path, f"no ModelPixelScaleTag ({GEOTIFF_PIXEL_SCALE_TAG}); "
                                       f"expected a GeoTIFF with its pixel scale in metres")
            sx, sy = float(scale.value[0]), float(scale.value[1])
            if not (math.isfinite(sx) and math.isfinite(sy) and sx > 0 and sy > 0):
                raise _dem_error(path, f"pixel scale ({sx}, {sy}) is not positive; expected "
                                       f"metres per pixel")
            if abs(sx - sy) > 1e-6 * max(sx, sy):
                raise _dem_error(path, f"non-square pixels ({sx} x {sy} m); expected equal x "
                                       f"and y pixel scales")
            nodata_tag = page.tags.get(GDAL_NODATA_TAG)
            nodata = None
            if nodata_tag is not None:
                text = str(nodata_tag.value).strip().strip("\x00")
                try:
                    nodata = float(text)
                except ValueError:
                    raise _dem_error(path, f"GDAL_NODATA tag {text!r} is not a number") from None
            arr = page.asarray()
    except InputError:
        raise
    except Exception as exc:  # tifffile raises many types for corrupt files
        raise _dem_error(path, f"not a readable TIFF ({type(exc).__name__}); "
                               f"{expected}") from None
    return arr.reshape(shape), sx, nodata


def _fill_missing(z: np.ndarray, missing: np.ndarray) -> np.ndarray:
    """Fill ``missing`` cells: nearest valid value, then smoothed inside the holes so a filled
    hole is a gentle surface rather than flat terraces meeting at a seam."""
    if not missing.any():
        return z
    dist, idx = scipy.ndimage.distance_transform_edt(missing, return_indices=True)
    filled = z[idx[0], idx[1]]
    # Smooth on the scale of the holes (half their widest inscribed radius), only inside them.
    sigma = float(np.clip(dist.max() / 2.0, 1.0, 50.0))
    smooth = cv2.GaussianBlur(filled, (0, 0), sigmaX=sigma, borderType=cv2.BORDER_REFLECT)
    filled[missing] = smooth[missing]
    return filled


def _same(a: float, b: float) -> bool:
    return abs(a - b) <= GRID_TOLERANCE * max(abs(a), abs(b))


def load_dem(path: str | Path, expected_shape: tuple[int, int],
             expected_mpp: float) -> tuple[np.ndarray, float]:
    """Read a co-registered GeoTIFF elevation model onto the image grid.

    Returns ``(elevation_m, mpp)``: float32 ``expected_shape`` metres (holes filled) and the
    pixel scale of that grid, ``expected_mpp`` [m/px]. A DEM on the same grid (shape equal,
    scale within 1 %) is used as is; one with another scale but the same extent (within 1 %)
    is resampled (bilinear when enlarging, area-averaged when shrinking, so no aliasing).
    Raises ``InputError`` for a missing/unreadable file, no pixel scale, more than 20 %
    no-data, or a DEM that does not cover the image.
    """
    p = Path(path)
    rows, cols = int(expected_shape[0]), int(expected_shape[1])
    if rows <= 0 or cols <= 0 or not (math.isfinite(expected_mpp) and expected_mpp > 0):
        raise InputError(f"image grid {cols} x {rows} at {expected_mpp} m/px is not valid")
    raw, dem_mpp, nodata = _read_geotiff(p)
    z = raw.astype(np.float32)
    missing = ~np.isfinite(z)
    if nodata is not None and math.isfinite(nodata):
        if raw.dtype.kind == "f":
            missing |= raw == raw.dtype.type(nodata)  # exact, as GDAL writes it
        elif float(nodata).is_integer():
            missing |= raw == int(nodata)
    frac = float(missing.mean())
    if frac > MAX_MISSING_FRACTION:
        raise _dem_error(p, f"{100 * frac:.0f} % of the cells are no-data; expected at most "
                            f"{100 * MAX_MISSING_FRACTION:.0f} %")
    z[missing] = 0.0
    z = _fill_missing(z, missing)

    out = fit_to_grid(z, dem_mpp, (rows, cols), expected_mpp)
    if out is None:
        raise _dem_error(p, f"{z.shape[1]} x {z.shape[0]} at {dem_mpp:g} m/px does not cover "
                            f"the image's {cols} x {rows} at {expected_mpp:g} m/px; give a "
                            f"co-registered DEM")
    return out, float(expected_mpp)


def fit_to_grid(z: np.ndarray, dem_mpp: float, shape: tuple[int, int],
                mpp: float) -> np.ndarray | None:
    """An elevation grid ``z`` at ``dem_mpp`` [m/px] on the image grid ``shape`` at ``mpp``:
    as is when shape and scale agree (within 1 %), resampled when only the extents agree
    (bilinear when enlarging, area-averaged when shrinking, so no aliasing); None when the
    extents differ. Returns float32 C-contiguous."""
    rows, cols = int(shape[0]), int(shape[1])
    drows, dcols = z.shape
    if (drows, dcols) == (rows, cols) and _same(dem_mpp, mpp):
        return np.ascontiguousarray(z, dtype=np.float32)
    if _same(dcols * dem_mpp, cols * mpp) and _same(drows * dem_mpp, rows * mpp):
        shrink = dcols > cols or drows > rows
        interp = cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
        out = cv2.resize(np.asarray(z, np.float32), (cols, rows), interpolation=interp)
        return np.ascontiguousarray(out, dtype=np.float32)
    return None



def describe_source(kind: str, path: str | Path | None = None,
                    sun_elevation_deg: float | None = None,
                    sun_azimuth_deg: float | None = None) -> str:
    """The run report's terrain line: ``"scene truth elevation"``, ``"dem: <path>"`` or
    ``"photoclinometry (sun el X deg, az Y deg)"``; ``kind`` is one of ``SOURCE_KINDS``."""
    if kind == "scene":
        return SCENE_TERRAIN
    if kind == "dem":
        if path is None:
            raise ValueError("describe_source('dem') needs the DEM path")
        return f"dem: {path}"
    if kind == "photoclinometry":
        if sun_elevation_deg is None or sun_azimuth_deg is None:
            raise ValueError("describe_source('photoclinometry') needs the sun elevation and "
                             "azimuth")
        return (f"photoclinometry (sun el {float(sun_elevation_deg):g} deg, "
                f"az {float(sun_azimuth_deg):g} deg)")
    raise ValueError(f"terrain source kind must be one of {SOURCE_KINDS}, got {kind!r}")
