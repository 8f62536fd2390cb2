"""Elevation models given with an orbital image, for simulating a plan made on a real image
(which has no scene truth), and the line the run report prints for the terrain it drove on.

``load_dem`` reads a DEM the user gives (``--dem FILE``): any single-band raster GDAL reads
(a GeoTIFF like an LROC NAC DTM, an ISIS3 cube, a PDS product), float32/float64/int16 metres,
and puts it on the image's grid:

- with the image's georeference (``GeoRef``) and a DEM with a geotransform: the same CRS (when
  both name one), an overlapping extent, and the DEM resampled onto the image grid by GDAL
  (bilinear where its posts are coarser, e.g. a 2 m DTM under a 0.5 m image; averaged where they
  are finer). A DEM that does not overlap the image is refused.
- without (a PNG image, or a DEM with only a ``ModelPixelScaleTag``): the DEM is trusted to
  share the image's origin; the same shape and scale (within 1 %), or the same extent at another
  scale (then resized).

No-data: the file's no-data value, NaN, and physically impossible heights (``|z|`` over
``MAX_ABS_HEIGHT_M``, e.g. an untagged 1e30 or -3.4e38) are no-data, said in the result's
``note``; holes are filled from their surroundings, and more than 20 % of no-data is refused.

Without a DEM the terrain comes from the image itself (``planner.orbital.photoclinometry``).
``describe_source`` names the source for the report.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import scipy.ndimage

from planner.core import raster
from planner.core.errors import InputError
from planner.core.georef import GeoRef

MAX_MISSING_FRACTION = 0.20  # a DEM with more holes than this is refused
GRID_TOLERANCE = 0.01  # relative: shapes/scales/extents within 1 % count as equal
DEM_DTYPES = (np.float32, np.float64, np.int16)
# Heights beyond this from the body's reference are not terrain: the Moon spans -9.1..+10.8 km,
# Mars -8.2..+21.2 km about its areoid (and ~-20 km at its poles against the mean sphere).
MAX_ABS_HEIGHT_M = 25_000.0
GDAL_NODATA_TAG = 42113  # where tifffile-made test DEMs put it; GDAL reads it as ``nodata``

SCENE_TERRAIN = "scene truth elevation"  # same words as sim.episode.SCENE_TERRAIN
SOURCE_KINDS = ("scene", "dem", "photoclinometry")
_EXPECTED = "expected a GeoTIFF elevation model (float32/float64/int16 metres)"


@dataclass(frozen=True)
class DemGrid:
    """A DEM on the image grid: ``elevation_m`` float32 metres (holes filled), ``mpp`` [m/px];
    ``nodata_cells`` and ``impossible_cells`` counted on the DEM's own grid; ``resampled``
    when its posts differed from the image's; ``note``: one line saying what was done to it
    (empty when it was used as it is)."""

    elevation_m: np.ndarray
    mpp: float
    nodata_cells: int
    impossible_cells: int
    resampled: bool
    note: str


def _dem_error(path: Path, what: str) -> InputError:
    return InputError(f"--dem {path}: {what}")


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


@dataclass(frozen=True)
class _Raw:
    z: np.ndarray  # float32, NaN where no-data
    georef: GeoRef | None
    mpp: float
    nodata_cells: int
    impossible_cells: int


def _read(path: Path) -> _Raw:
    """The DEM's heights (NaN at no-data), georeference and post spacing."""
    from rasterio.errors import NotGeoreferencedWarning, RasterioError, RasterioIOError

    if not path.is_file():
        raise _dem_error(path, f"no such file; {_EXPECTED}")
    import rasterio

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            ds = rasterio.open(path)
    except RasterioIOError:
        raise _dem_error(path, f"not a readable TIFF or other GDAL raster; {_EXPECTED}") from None
    with ds, warnings.catch_warnings():
        warnings.simplefilter("ignore", NotGeoreferencedWarning)
        if ds.count != 1 or ds.subdatasets:  # bands, or a stack of pages
            raise _dem_error(path, f"array shape {(ds.count, ds.height, ds.width)} is not a "
                                   f"single-band raster; {_EXPECTED}")
        n = ds.height * ds.width
        if n == 0 or n > raster.MAX_PIXELS:
            raise _dem_error(path, f"{ds.width} x {ds.height} pixels is empty or over this "
                                   f"machine's limit of {raster.MAX_PIXELS:,}; crop it to the site")
        dtype = np.dtype(ds.dtypes[0])
        if dtype not in [np.dtype(d) for d in DEM_DTYPES]:
            raise _dem_error(path, f"sample type {dtype} not supported; {_EXPECTED}")
        georef = raster.georef_of(ds)
        if georef is not None:
            mpp = raster.georef_mpp(f"--dem {path}", georef, ds.crs)
        else:
            scale = raster.tiff_pixel_scale(path) if ds.driver == "GTiff" else None
            if scale is None:
                raise _dem_error(path, f"no geotransform and no ModelPixelScaleTag "
                                       f"({raster.GEOTIFF_PIXEL_SCALE_TAG}); expected a GeoTIFF "
                                       f"with its pixel scale in metres")
            sx, sy = scale
            if not (math.isfinite(sx) and math.isfinite(sy) and sx > 0 and sy > 0):
                raise _dem_error(path, f"pixel scale ({sx}, {sy}) is not positive; expected "
                                       f"metres per pixel")
            if abs(sx - sy) > 1e-6 * max(sx, sy):
                raise _dem_error(path, f"non-square pixels ({sx} x {sy} m); expected equal x "
                                       f"and y pixel scales")
            mpp = sx
        nodata = ds.nodata
        try:
            raw = ds.read(1)
        except (RasterioError, MemoryError) as exc:
            raise _dem_error(path, f"could not decode the heights ({type(exc).__name__}); "
                                   f"{_EXPECTED}") from None
    z = raw.astype(np.float32)
    missing = ~np.isfinite(z)
    if nodata is not None and math.isfinite(nodata):
        if raw.dtype.kind == "f":
            missing |= raw == raw.dtype.type(nodata)  # exact, as GDAL writes it
        elif float(nodata).is_integer():
            missing |= raw == int(nodata)
    nodata_cells = int(missing.sum())
    impossible = ~missing & (np.abs(z) > MAX_ABS_HEIGHT_M)
    z[missing | impossible] = np.nan
    return _Raw(z, georef, float(mpp), nodata_cells, int(impossible.sum()))


def _on_georef(p: Path, raw: _Raw, georef: GeoRef, shape: tuple[int, int],
               dem_crs_wkt: str | None) -> np.ndarray:
    """The DEM resampled by GDAL onto the image grid ``georef`` x ``shape`` (NaN off the DEM)."""
    from rasterio.crs import CRS
    from rasterio.transform import Affine
    from rasterio.warp import Resampling, reproject

    if georef.crs_wkt is not None and dem_crs_wkt is not None:
        if CRS.from_wkt(georef.crs_wkt) != CRS.from_wkt(dem_crs_wkt):
            name = georef.authority or CRS.from_wkt(georef.crs_wkt).to_string()[:60]
            raise _dem_error(p, f"its CRS differs from the image's ({name}); expected a DEM in "
                                f"the image's map projection")
    ix0, iy0, ix1, iy1 = georef.bounds(shape)
    dx0, dy0, dx1, dy1 = raw.georef.bounds(raw.z.shape)
    if min(ix1, dx1) <= max(ix0, dx0) or min(iy1, dy1) <= max(iy0, dy0):
        raise _dem_error(p, f"its extent x {dx0:.1f}..{dx1:.1f}, y {dy0:.1f}..{dy1:.1f} does "
                            f"not overlap the image's x {ix0:.1f}..{ix1:.1f}, "
                            f"y {iy0:.1f}..{iy1:.1f} (map units); give a DEM of the image's site")
    wkt = georef.crs_wkt or dem_crs_wkt
    # Both grids are in one CRS: GDAL's coordinate transform is the identity, only the grids
    # differ. Without a CRS on either side any one CRS stands in for the shared map frame.
    crs = CRS.from_wkt(wkt) if wkt is not None else CRS.from_string("+proj=eqc +R=1737400 +units=m")
    finer = raw.mpp < georef.pixel_size[0] * (1 - GRID_TOLERANCE)
    out = np.full(shape, np.nan, np.float32)
    reproject(raw.z, out, src_transform=Affine(*raw.georef.transform), src_crs=crs,
              src_nodata=np.nan, dst_transform=Affine(*georef.transform), dst_crs=crs,
              dst_nodata=np.nan,
              resampling=Resampling.average if finer else Resampling.bilinear)
    return out


def _on_shape(p: Path, z: np.ndarray, dem_mpp: float, rows: int, cols: int,
              mpp: float) -> np.ndarray:
    """The DEM on an image grid with no georeference: same grid, or same extent (resized)."""
    out = fit_to_grid(z, dem_mpp, (rows, cols), mpp)
    if out is None:
        raise _dem_error(p, f"{z.shape[1]} x {z.shape[0]} at {dem_mpp:g} m/px does not cover "
                            f"the image's {cols} x {rows} at {mpp:g} m/px; give a "
                            f"co-registered DEM")
    return out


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


def read_dem(path: str | Path, expected_shape: tuple[int, int], expected_mpp: float,
             georef: GeoRef | None = None) -> DemGrid:
    """The DEM at ``path`` on the image grid (``expected_shape`` at ``expected_mpp`` m/px, and
    ``georef`` when the image has one: see the module doc). ``InputError`` for a missing or
    unreadable file, no scale, another CRS, no overlap, or more than 20 % no-data."""
    p = Path(path)
    rows, cols = int(expected_shape[0]), int(expected_shape[1])
    if rows <= 0 or cols <= 0 or not (math.isfinite(expected_mpp) and expected_mpp > 0):
        raise InputError(f"image grid {cols} x {rows} at {expected_mpp} m/px is not valid")
    raw = _read(p)
    z = raw.z
    if georef is not None and raw.georef is not None:
        crs_wkt = _dem_crs(p)
        z = _on_georef(p, raw, georef, (rows, cols), crs_wkt)
    else:
        missing = np.isnan(z)
        if missing.any():  # resize needs finite values: fill first, then mark nothing missing
            frac = float(missing.mean())
            _check_missing(p, frac, "of the cells are no-data")
            z = _fill_missing(np.where(missing, 0.0, z).astype(np.float32), missing)
        z = _on_shape(p, z, raw.mpp, rows, cols, float(expected_mpp))
    missing = np.isnan(z)
    _check_missing(p, float(missing.mean()), "of the image's cells have no DEM height "
                   "(no-data or outside the DEM)")
    z = _fill_missing(np.where(missing, 0.0, z).astype(np.float32), missing)
    resampled = z.shape != raw.z.shape or not _same(raw.mpp, expected_mpp)
    parts = []
    if resampled:
        parts.append(f"{raw.z.shape[1]} x {raw.z.shape[0]} at {raw.mpp:g} m/px resampled "
                     f"onto the image's {cols} x {rows} at {expected_mpp:g} m/px")
    if raw.nodata_cells:
        parts.append(f"{raw.nodata_cells} no-data cells filled")
    if raw.impossible_cells:
        parts.append(f"{raw.impossible_cells} cells with impossible heights (|z| > "
                     f"{MAX_ABS_HEIGHT_M / 1000:g} km) treated as no-data and filled")
    return DemGrid(np.ascontiguousarray(z, dtype=np.float32), float(expected_mpp),
                   raw.nodata_cells, raw.impossible_cells, resampled, "; ".join(parts))


def _dem_crs(p: Path) -> str | None:
    import rasterio

    with rasterio.open(p) as ds:
        return None if ds.crs is None else ds.crs.to_wkt()


def _check_missing(p: Path, frac: float, what: str) -> None:
    if frac > MAX_MISSING_FRACTION:
        raise _dem_error(p, f"{100 * frac:.0f} % {what}; expected at most "
                            f"{100 * MAX_MISSING_FRACTION:.0f} %")


def load_dem(path: str | Path, expected_shape: tuple[int, int], expected_mpp: float,
             georef: GeoRef | None = None, *,
             log: Callable[[str], None] | None = None) -> tuple[np.ndarray, float]:
    """``(elevation_m, mpp)`` of ``read_dem``: float32 ``expected_shape`` metres on the image
    grid, holes filled, and its pixel scale ``expected_mpp``. ``log`` gets the one-line note
    (what was resampled, what was no-data) when there is one."""
    dem = read_dem(path, expected_shape, expected_mpp, georef)
    if log is not None and dem.note:
        log(f"--dem {path}: {dem.note}")
    return dem.elevation_m, dem.mpp


def describe_source(kind: str, path: str | Path | None = None,
                    sun_elevation_deg: float | None = None,
                    sun_azimuth_deg: float | None = None, note: str = "") -> str:
    """The run report's terrain line: ``"scene truth elevation"``, ``"dem: <path>"`` (then
    `` (<note>)``, what ``read_dem`` did to it, when given) or ``"photoclinometry (sun el X
    deg, az Y deg)"``; ``kind`` is one of ``SOURCE_KINDS``."""
    if kind == "scene":
        return SCENE_TERRAIN
    if kind == "dem":
        if path is None:
            raise ValueError("describe_source('dem') needs the DEM path")
        return f"dem: {path}" + (f" ({note})" if note else "")
    if kind == "photoclinometry":
        if sun_elevation_deg is None or sun_azimuth_deg is None:
            raise ValueError("describe_source('photoclinometry') needs the sun elevation and "
                             "azimuth")
        return (f"photoclinometry (sun el {float(sun_elevation_deg):g} deg, "
                f"az {float(sun_azimuth_deg):g} deg)")
    raise ValueError(f"terrain source kind must be one of {SOURCE_KINDS}, got {kind!r}")
