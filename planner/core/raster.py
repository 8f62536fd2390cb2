"""Read an orbital image: any single-band 8- or 16-bit raster GDAL reads (GeoTIFF, ISIS3 cube,
PDS3/PDS4 label, JPEG2000, PNG, ...), with its pixel scale, georeference and, where the label
has them, its illumination angles; validate an image array (``check_image``); the one 8-bit
conversion (``to_uint8``).

The scale and the georeference come from the file (its geotransform and CRS, through rasterio);
a file with none (a PNG) needs the caller's ``--mpp`` and gets site metres as map coordinates.
A TIFF with only a ``ModelPixelScaleTag`` (no tiepoint, so no geotransform for GDAL) keeps its
scale. The size is checked from the header, before any decoding, against a pixel limit set by
the machine's memory (``pixel_limit``). Everything a user can get wrong raises ``InputError``
with one line naming the file and what is expected.

The image's sun comes from its label (PDS3/ISIS3, ``planner.core.label``) and from a sidecar
JSON beside it when there is one (``IMAGE.json`` for ``IMAGE.png``, or ``IMAGE.png.json``; see
``read_sidecar``), an angle of the sidecar over the label's.
"""

from __future__ import annotations

import json
import os
import struct
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from planner.core.errors import InputError
from planner.core.georef import GeoRef
from planner.core.illumination import Illumination
from planner.core.label import illumination_from_tags

MPP_RANGE = (0.01, 1000.0)  # metres per pixel accepted
GEOTIFF_PIXEL_SCALE_TAG = 33550
GEOTIFF_TIEPOINT_TAG = 33922
# Peak memory of planning per image pixel (hazard detection's label and float32 grids, the
# C-spaces, costmap and search buffers): `rover-mission plan` on the built-in 2560 x 2560
# scene peaked at 1.29 GB resident, about 150 B/px over the interpreter's own ~0.3 GB.
PLAN_BYTES_PER_PIXEL = 160
MEMORY_SHARE = 0.8  # of the memory available when the limit is set: leave the rest to others
_FALLBACK_MEMORY_B = 4 * 2**30  # when the machine does not say


def _available_memory_b() -> int:
    """Memory this process may use: MemAvailable, bounded by a cgroup limit when one is set."""
    avail = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                avail = int(line.split()[1]) * 1024
                break
    except OSError:
        pass
    if avail is None:
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            avail = _FALLBACK_MEMORY_B
    try:
        text = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if text.isdigit():
            avail = min(avail, int(text))
    except OSError:
        pass
    return int(avail)


def pixel_limit(bytes_per_pixel: int = PLAN_BYTES_PER_PIXEL) -> int:
    """The largest image (pixels) whose planning fits in this machine's memory now."""
    return max(1, int(MEMORY_SHARE * _available_memory_b() / bytes_per_pixel))


MAX_PIXELS = pixel_limit()  # set once at import; tests may lower it

_GRAY_TYPES = ("uint8", "uint16")
# A compressed single-file image holding over this many pixels per byte is a corrupt or
# hostile header (orbital images compress a few times, never a thousand): refuse it before
# the decoder allocates what the header declares, whatever memory the machine has.
MAX_PIXELS_PER_BYTE = 1000
_COMPRESSED_DRIVERS = ("JP2OpenJPEG", "PNG", "JPEG")


@dataclass(frozen=True)
class OrbitalImage:
    """A grayscale orbital image. ``pixels`` is 2-D uint8 or uint16, row 0 at the top (north).
    ``georef``: the file's CRS and transform (None: no georeference in the file);
    ``illumination``: the sun of the image's label and sidecar (unknown angles None);
    ``metadata`` names the sidecar it came from (None: no sidecar)."""

    pixels: np.ndarray
    mpp: float
    source: str
    mpp_from: str  # "geotiff", another GDAL driver's name in lower case, or "argument"
    georef: GeoRef | None = None
    illumination: Illumination = field(default_factory=Illumination)
    metadata: str | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.pixels.shape[0]), int(self.pixels.shape[1])

    @property
    def map_georef(self) -> GeoRef:
        """The file's georeference, or site metres (no CRS) for a file without one."""
        return self.georef if self.georef is not None else GeoRef.site(self.shape, self.mpp)


def _check_size(name: str, rows: int, cols: int, bands: int = 1) -> None:
    if rows == 0 or cols == 0:
        raise InputError(f"{name}: image is empty ({rows} x {cols} pixels)")
    if rows * cols * max(bands, 1) > MAX_PIXELS:
        raise InputError(f"{name}: image of {cols} x {rows} pixels is over this machine's limit "
                         f"of {MAX_PIXELS:,} pixels (its free memory); crop it to the site first")


def _to_gray(name: str, arr: np.ndarray) -> np.ndarray:
    """Accept 2-D arrays, and 3-D ones (band, row, col) whose colour bands are all equal."""
    if arr.ndim == 3:
        if arr.shape[0] == 1:
            arr = arr[0]
        elif arr.shape[0] in (3, 4) and np.array_equal(arr[0], arr[1]) and np.array_equal(
                arr[0], arr[2]):
            arr = arr[0]
        else:
            raise InputError(f"{name}: colour image ({arr.shape[0]} bands); expected a "
                             f"single-channel grayscale orbital image")
    if arr.ndim != 2:
        raise InputError(f"{name}: expected a 2-D grayscale image, got array shape {arr.shape}")
    if arr.dtype not in (np.uint8, np.uint16):
        raise InputError(f"{name}: pixel type {arr.dtype} not supported; expected 8- or 16-bit "
                         f"unsigned integers")
    return np.ascontiguousarray(arr)


def _png_complete(path: Path) -> bool:
    """True when the PNG's chunks run whole up to ``IEND`` (GDAL zero-fills a truncated PNG
    without a word). Reads only the 8-byte chunk headers."""
    size = path.stat().st_size
    with open(path, "rb") as fh:
        if fh.read(8) != b"\x89PNG\r\n\x1a\n":
            return False
        pos = 8
        while pos + 12 <= size:
            fh.seek(pos)
            head = fh.read(8)
            length, kind = struct.unpack(">I4s", head)
            pos += 12 + length  # length, type, data, CRC
            if pos > size:
                return False
            if kind == b"IEND":
                return True
    return False


def tiff_pixel_scale(path: Path) -> tuple[float, float] | None:
    """``ModelPixelScaleTag`` (x, y) of a TIFF that has no geotransform for GDAL (a scale and
    no tiepoint), or None."""
    import tifffile

    try:
        with tifffile.TiffFile(path) as tif:
            tag = tif.pages[0].tags.get(GEOTIFF_PIXEL_SCALE_TAG) if tif.pages else None
            return None if tag is None else (float(tag.value[0]), float(tag.value[1]))
    except Exception:  # not a TIFF after all: no tag
        return None


def georef_of(ds: object) -> GeoRef | None:
    """The ``GeoRef`` of an open rasterio dataset, or None when GDAL found no geotransform."""
    t = ds.transform
    if t.is_identity and not ds.gcps[0]:
        return None
    crs = ds.crs
    wkt = authority = None
    if crs is not None:
        wkt = crs.to_wkt()
        auth = crs.to_authority()
        authority = None if auth is None else f"{auth[0]}:{auth[1]}"
    return GeoRef((t.a, t.b, t.c, t.d, t.e, t.f), wkt, authority)


def georef_mpp(name: str, georef: GeoRef, crs: object) -> float:
    """Metres per pixel of a north-up, square-pixel georeference in a projected CRS."""
    if not georef.north_up:
        raise InputError(f"{name}: the image is rotated or flipped in its map (transform "
                         f"{georef.transform}); expected north up, rows running south")
    sx, sy = georef.pixel_size
    if abs(sx - sy) > 1e-6 * max(sx, sy):
        raise InputError(f"{name}: non-square pixels ({sx:g} x {sy:g}); expected equal x and y "
                         f"pixel scales")
    if crs is not None and crs.is_geographic:
        raise InputError(f"{name}: the CRS is geographic (pixels in degrees); expected a map "
                         f"projection in metres: reproject the image first")
    factor = 1.0
    if crs is not None and crs.is_projected:
        factor = float(crs.linear_units_factor[1])
    return sx * factor


def open_raster(path: Path, what: str):
    """rasterio dataset of ``path``, or an ``InputError`` naming ``what`` is expected."""
    import rasterio
    from rasterio.errors import NotGeoreferencedWarning, RasterioIOError

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            return rasterio.open(path)
    except RasterioIOError:
        raise InputError(f"{path}: not a raster GDAL can read; expected {what}") from None


def _expected() -> str:
    return "a grayscale GeoTIFF, ISIS3 cube, PDS3/PDS4 image, JPEG2000 or PNG"


def load_image(path: str | Path, mpp: float | None = None) -> OrbitalImage:
    """Load a grayscale orbital image, its pixel scale in metres per pixel, its georeference
    and its label's illumination.

    ``mpp`` is required unless the file has a geotransform (or a GeoTIFF pixel scale); when
    both are given they must agree (within 1 %), so a wrong scale is never applied silently.
    """
    from rasterio.errors import NotGeoreferencedWarning, RasterioError

    p = Path(path)
    name = str(p)
    if not p.exists():
        raise InputError(f"{name}: no such file; expected {_expected()}")
    if not p.is_file():
        raise InputError(f"{name}: not a file; expected {_expected()}")
    if mpp is not None and not (MPP_RANGE[0] <= mpp <= MPP_RANGE[1]):
        raise InputError(f"--mpp {mpp}: pixel scale must be between {MPP_RANGE[0]} and "
                         f"{MPP_RANGE[1]} metres per pixel")
    ds = open_raster(p, _expected())
    with ds, warnings.catch_warnings():
        warnings.simplefilter("ignore", NotGeoreferencedWarning)
        # The header only: nothing is decoded before the size is known to fit.
        _check_size(name, ds.height, ds.width, ds.count)
        size_b = p.stat().st_size
        if ds.driver in _COMPRESSED_DRIVERS and ds.height * ds.width > MAX_PIXELS_PER_BYTE * size_b:
            raise InputError(f"{name}: header declares {ds.width} x {ds.height} pixels in "
                             f"{size_b:,} bytes (over {MAX_PIXELS_PER_BYTE} pixels a byte); "
                             f"expected an intact image file")
        if ds.driver == "PNG" and not _png_complete(p):
            raise InputError(f"{name}: PNG is truncated or corrupt (its chunks do not run whole "
                             f"to IEND); expected an intact image file")
        if ds.count not in (1, 3, 4):
            raise InputError(f"{name}: {ds.count} bands; expected a single-band grayscale image")
        dtype = ds.dtypes[0]
        if dtype not in _GRAY_TYPES:
            raise InputError(f"{name}: pixel type {dtype} not supported; expected 8- or 16-bit "
                             f"unsigned integers")
        georef = georef_of(ds)
        driver = ds.driver
        file_mpp = None
        if georef is not None:
            file_mpp = georef_mpp(name, georef, ds.crs)
        elif driver == "GTiff":
            scale = tiff_pixel_scale(p)
            if scale is not None:
                sx, sy = scale
                if abs(sx - sy) > 1e-6 * max(sx, sy):
                    raise InputError(f"{name}: non-square pixels ({sx} x {sy}); expected equal "
                                     f"x and y pixel scales")
                file_mpp = sx
        sun = illumination_from_tags(ds, name, map_projected=georef is not None
                                     and ds.crs is not None)
        try:
            arr = ds.read()
        except (RasterioError, MemoryError) as exc:
            raise InputError(f"{name}: could not decode the pixels ({type(exc).__name__}); "
                             f"expected {_expected()}") from None
    arr = _to_gray(name, arr)
    sidecar = sidecar_path(p)
    if sidecar is not None:
        side = read_sidecar(sidecar)
        base = sun or Illumination()
        sun = Illumination(
            base.sun_elevation_deg if side.sun_elevation_deg is None else side.sun_elevation_deg,
            base.sun_azimuth_deg if side.sun_azimuth_deg is None else side.sun_azimuth_deg)
    sun = sun or Illumination()
    meta = None if sidecar is None else str(sidecar)
    mpp_from = "geotiff" if driver == "GTiff" else driver.lower()
    if file_mpp is not None:
        if not (MPP_RANGE[0] <= file_mpp <= MPP_RANGE[1]):
            raise InputError(f"{name}: pixel scale {file_mpp:g} m/px in the file is out of "
                             f"range {MPP_RANGE}; pass --mpp for a projected image in metres")
        if mpp is not None and abs(mpp - file_mpp) > 0.01 * file_mpp:
            raise InputError(f"--mpp {mpp} disagrees with the pixel scale {file_mpp:g} m/px in "
                             f"{name}; drop --mpp or correct the file")
        return OrbitalImage(arr, float(file_mpp), name, mpp_from, georef, sun, meta)
    if mpp is None:
        raise InputError(f"{name}: no pixel scale in the file; give it with --mpp M "
                         f"(metres per pixel)")
    return OrbitalImage(arr, float(mpp), name, "argument", None, sun, meta)


SIDECAR_KEYS = ("sun_elevation_deg", "sun_azimuth_deg")


def sidecar_path(image_path: str | Path) -> Path | None:
    """The metadata sidecar of an image: ``IMAGE.json`` beside ``IMAGE.png`` (any image
    suffix), else ``IMAGE.png.json``; None when neither exists."""
    p = Path(image_path)
    for cand in (p.with_suffix(".json"), p.with_name(p.name + ".json")):
        if cand != p and cand.is_file():
            return cand
    return None


def read_sidecar(path: str | Path) -> Illumination:
    """The sun of an image's sidecar JSON: an object with ``sun_elevation_deg`` (90 minus the
    label's incidence angle) and ``sun_azimuth_deg`` (clockwise from image up, toward the
    sun), either optional; other keys are the caller's and ignored."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{p}: not a readable JSON sidecar ({type(exc).__name__}); expected "
                         f"an object with {' and/or '.join(SIDECAR_KEYS)}") from None
    if not isinstance(doc, dict):
        raise InputError(f"{p}: expected a JSON object with {' and/or '.join(SIDECAR_KEYS)}")
    try:
        return Illumination(doc.get("sun_elevation_deg"), doc.get("sun_azimuth_deg"))
    except InputError as exc:
        raise InputError(f"{p}: {str(exc).removeprefix('illumination: ')}") from None


def check_image(image: np.ndarray, mpp: float, name: str = "image") -> np.ndarray:
    """Validate a 2-D image (at least 3 x 3, integer or float pixels) and its pixel scale;
    return the image as an array."""
    img = np.asarray(image)
    if img.ndim != 2:
        raise InputError(f"{name} must be a 2-D grayscale array, got shape {img.shape}")
    if img.shape[0] < 3 or img.shape[1] < 3:
        raise InputError(f"{name} must be at least 3 x 3 pixels, got {img.shape}")
    if not (np.issubdtype(img.dtype, np.integer) or np.issubdtype(img.dtype, np.floating)):
        raise InputError(f"{name} must hold integer or float pixels, got {img.dtype}")
    if not (isinstance(mpp, int | float | np.floating | np.integer) and np.isfinite(mpp)
            and mpp > 0):
        raise InputError(f"pixel scale mpp must be a finite number > 0 m/px, got {mpp!r}")
    return img


def to_uint8(image: np.ndarray, percentiles: tuple[float, float] = (0.5, 99.5)) -> np.ndarray:
    """8-bit version of an image (for MSER, the pit search, pictures): the one conversion.

    uint8 is used as it is. Other integer types (uint16) and floats are mapped linearly from
    their ``percentiles`` (robust to hot or dead pixels that a min-max stretch would let
    dominate) onto 0..255. Integer data is only ever compressed, never expanded: spreading
    fewer than 256 used levels over 0..255 leaves empty grey levels between them, and MSER's
    stability measure (region growth over ``delta`` levels) then sees every region as stable.
    A flat image maps to mid-grey.
    """
    img = np.asarray(image)
    if img.dtype == np.uint8:
        return img
    integer = np.issubdtype(img.dtype, np.integer)
    finite = img if integer else img[np.isfinite(img)]
    if finite.size == 0:
        raise InputError("image has no finite pixel values")
    lo, hi = (float(v) for v in np.percentile(finite, percentiles))
    if hi <= lo:  # over 99 % of the image one value: use the full range instead
        lo, hi = float(finite.min()), float(finite.max())
    if hi <= lo:
        return np.full(img.shape, 128, np.uint8)
    gain = 255.0 / (hi - lo)
    if integer:
        # The spacing of the levels actually used (8-bit data saved as 16-bit is spaced by
        # 257, say): never map one level step onto more than one grey level.
        sub = finite.ravel()[:: max(1, finite.size // 1_000_000)]
        used = np.unique(sub[(sub >= lo) & (sub <= hi)])
        step = float(np.median(np.diff(used))) if len(used) > 1 else 1.0
        if gain * step > 1.0:
            gain = 1.0 / step
            lo = max(lo - (255.0 / gain - (hi - lo)) / 2.0, float(finite.min()))  # centred
    scaled = (img.astype(np.float32) - np.float32(lo)) * np.float32(gain)
    return np.clip(np.nan_to_num(scaled, nan=0.0), 0, 255).astype(np.uint8)
