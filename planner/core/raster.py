"""Read an orbital image (PNG, TIFF/GeoTIFF, JPEG2000; 8 or 16 bit grayscale) and its pixel scale;
validate an image array (``check_image``); the one 8-bit conversion (``to_uint8``).

The pixel scale comes from the GeoTIFF ``ModelPixelScaleTag`` where present, else from the
caller (``--mpp``). The image's sun comes from a sidecar JSON beside it when there is one
(``IMAGE.json`` for ``IMAGE.png``, or ``IMAGE.png.json``; see ``read_sidecar``). Everything a
user can get wrong raises ``InputError`` with one line naming the file and what is expected.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from planner.core.errors import InputError
from planner.core.illumination import Illumination

MAX_PIXELS = 200_000_000  # ~14k x 14k: beyond this the grids (float32 + int64 buffers) exceed RAM
MPP_RANGE = (0.01, 1000.0)  # metres per pixel accepted
GEOTIFF_PIXEL_SCALE_TAG = 33550
GEOTIFF_TIEPOINT_TAG = 33922

_PNG = (".png",)
_TIFF = (".tif", ".tiff")
_JP2 = (".jp2", ".j2k", ".jpx", ".jpf")


@dataclass(frozen=True)
class OrbitalImage:
    """A grayscale orbital image. ``pixels`` is 2-D uint8 or uint16, row 0 at the top (north).
    ``illumination`` is the sun of the image's metadata (unknown angles None); ``metadata``
    names the sidecar it came from (None: no sidecar)."""

    pixels: np.ndarray
    mpp: float
    source: str
    mpp_from: str  # "geotiff" or "argument"
    illumination: Illumination = field(default_factory=Illumination)
    metadata: str | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.pixels.shape[0]), int(self.pixels.shape[1])


def _check_size(name: str, rows: int, cols: int) -> None:
    if rows == 0 or cols == 0:
        raise InputError(f"{name}: image is empty ({rows} x {cols} pixels)")
    if rows * cols > MAX_PIXELS:
        raise InputError(f"{name}: image of {cols} x {rows} pixels is over the limit of "
                         f"{MAX_PIXELS:,} pixels; crop it to the site first")


def _png_size(path: Path) -> tuple[int, int] | None:
    head = path.read_bytes()[:24] if path.stat().st_size >= 24 else b""
    if head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        return None
    cols, rows = struct.unpack(">II", head[16:24])
    return rows, cols


def _to_gray(name: str, arr: np.ndarray) -> np.ndarray:
    """Accept 2-D arrays, and 3-D ones whose colour channels are all equal (gray stored as RGB)."""
    if arr.ndim == 3 and arr.shape[2] in (1, 3, 4):
        channels = arr[..., :3] if arr.shape[2] >= 3 else arr
        if arr.shape[2] == 1 or (np.array_equal(channels[..., 0], channels[..., 1])
                                 and np.array_equal(channels[..., 0], channels[..., 2])):
            arr = channels[..., 0]
        else:
            raise InputError(f"{name}: colour image ({arr.shape[2]} channels); expected a "
                             f"single-channel grayscale orbital image")
    if arr.ndim != 2:
        raise InputError(f"{name}: expected a 2-D grayscale image, got array shape {arr.shape}")
    if arr.dtype not in (np.uint8, np.uint16):
        raise InputError(f"{name}: pixel type {arr.dtype} not supported; expected 8- or 16-bit "
                         f"unsigned integers")
    return np.ascontiguousarray(arr)


def _read_png(path: Path) -> np.ndarray:
    import cv2

    size = _png_size(path)
    if size is None:
        raise InputError(f"{path}: not a readable PNG file")
    _check_size(str(path), *size)
    arr = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if arr is None:
        raise InputError(f"{path}: not a readable PNG file")
    if arr.ndim == 3:  # OpenCV gives BGR(A); channel order does not matter for the gray test
        arr = arr[..., [2, 1, 0, *range(3, arr.shape[2])]] if arr.shape[2] >= 3 else arr
    return arr


def _read_tiff(path: Path) -> tuple[np.ndarray, float | None]:
    import tifffile

    try:
        with tifffile.TiffFile(path) as tif:
            page = tif.pages[0]
            shape = page.shape
            _check_size(str(path), int(shape[0]), int(shape[1]) if len(shape) > 1 else 0)
            scale = page.tags.get(GEOTIFF_PIXEL_SCALE_TAG)
            mpp = None
            if scale is not None:
                sx, sy = float(scale.value[0]), float(scale.value[1])
                if abs(sx - sy) > 1e-6 * max(sx, sy):
                    raise InputError(f"{path}: non-square pixels ({sx} x {sy}); expected equal "
                                     f"x and y pixel scales")
                mpp = sx
            arr = page.asarray()
    except InputError:
        raise
    except Exception as exc:  # tifffile raises many types for corrupt files
        raise InputError(f"{path}: not a readable TIFF file ({type(exc).__name__})") from None
    return arr, mpp


def _read_jp2(path: Path) -> np.ndarray:
    import imagecodecs

    try:
        arr = imagecodecs.jpeg2k_decode(path.read_bytes())
    except Exception as exc:
        raise InputError(f"{path}: not a readable JPEG2000 file ({type(exc).__name__})") from None
    return arr


def load_image(path: str | Path, mpp: float | None = None) -> OrbitalImage:
    """Load a grayscale orbital image and its pixel scale in metres per pixel.

    ``mpp`` is required unless the file is a GeoTIFF with a pixel-scale tag; when both are
    given they must agree (within 1 %), so a wrong scale is never applied silently.
    """
    p = Path(path)
    name = str(p)
    if not p.exists():
        raise InputError(f"{name}: no such file; expected a PNG, TIFF/GeoTIFF or JPEG2000 image")
    if not p.is_file():
        raise InputError(f"{name}: not a file; expected a PNG, TIFF/GeoTIFF or JPEG2000 image")
    if mpp is not None and not (MPP_RANGE[0] <= mpp <= MPP_RANGE[1]):
        raise InputError(f"--mpp {mpp}: pixel scale must be between {MPP_RANGE[0]} and "
                         f"{MPP_RANGE[1]} metres per pixel")
    suffix = p.suffix.lower()
    tag_mpp = None
    if suffix in _PNG:
        arr = _read_png(p)
    elif suffix in _TIFF:
        arr, tag_mpp = _read_tiff(p)
    elif suffix in _JP2:
        arr = _read_jp2(p)
    else:
        raise InputError(f"{name}: unsupported file type {suffix!r}; expected .png, .tif/.tiff "
                         f"or .jp2")
    arr = _to_gray(name, np.asarray(arr))
    _check_size(name, *arr.shape)
    sidecar = sidecar_path(p)
    sun = read_sidecar(sidecar) if sidecar is not None else Illumination()
    meta = None if sidecar is None else str(sidecar)
    if tag_mpp is not None:
        if not (MPP_RANGE[0] <= tag_mpp <= MPP_RANGE[1]):
            raise InputError(f"{name}: GeoTIFF pixel scale {tag_mpp} m/px is out of range "
                             f"{MPP_RANGE}; pass --mpp for a projected image in metres")
        if mpp is not None and abs(mpp - tag_mpp) > 0.01 * tag_mpp:
            raise InputError(f"--mpp {mpp} disagrees with the pixel scale {tag_mpp} m/px in "
                             f"{name}; drop --mpp or correct the file")
        return OrbitalImage(arr, float(tag_mpp), name, "geotiff", sun, meta)
    if mpp is None:
        raise InputError(f"{name}: no pixel scale in the file; give it with --mpp M "
                         f"(metres per pixel)")
    return OrbitalImage(arr, float(mpp), name, "argument", sun, meta)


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
