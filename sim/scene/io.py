"""Save a scene to a folder a GIS user can open, and load it back.

Folder layout (every file written atomically, temp file then rename):

- ``image.png``, ``image.tif``: the orbital image (8-bit; the TIFF is a GeoTIFF);
- ``elevation.tif``: bare elevation, float32 GeoTIFF [m]; ``albedo.tif``: float32 GeoTIFF;
- ``dtm.tif``: the orbital DTM product the planner may use (``sim.scene.dtm``: 2 m posts, the
  same extent, float32 GeoTIFF [m]; ``--dem DIR/dtm.tif``), ``dtm.json`` how it was made;
- ``hazard_mask.png``: 255 where a truth hazard lies;
- ``truth.json``: hazards, pit outline, mounds, params, seed, sun, frame description;
- ``rocks.csv`` (every rock), ``craters.csv`` (every crater, fresh or degraded);
- ``params.json``: the ``SceneParams``; ``preview.png``: the image with the truth drawn over.

GeoTIFF georeferencing is in the site frame (ENU metres, origin at the grid centre):
ModelPixelScaleTag (33550) = (mpp, mpp, 0), ModelTiepointTag (33922) ties the outer corner of
pixel (0, 0) to (x0, y0) = (-W mpp / 2, +H mpp / 2), and a GeoKeyDirectory (34735) declares a
user-defined projected system in metres with pixels as areas.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import tifffile

from planner.core.atomic import atomic_write_json, atomic_write_with
from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.core.illumination import DEFAULT_SUN_AZIMUTH_DEG, DEFAULT_SUN_ELEVATION_DEG
from sim.scene.craters import CRATER_DTYPE
from sim.scene.dtm import OrbitalDTM, orbital_dtm
from sim.scene.generate import Hazard, Scene, SceneParams, viable_lz_fraction
from sim.scene.pit import PitTruth
from sim.scene.render import render_orbital
from sim.scene.rocks import ROCK_DTYPE
from sim.scene.terrain import MOUND_DTYPE

CITATION = "Synthetic Lacus Mortis site frame: ENU metres, origin at grid centre|"
FRAME_DESCRIPTION = ("pixel (col, row), row 0 at the top (north), pixel centres at integers; "
                     "site (x_m, y_m) ENU metres, x east, y north, origin at the grid centre: "
                     "x_m = (col - (W-1)/2) mpp, y_m = ((H-1)/2 - row) mpp")
# The rendering angles of a saved scene; the default sun is planner.core.illumination's.
DEFAULT_SUN = {"elevation_deg": DEFAULT_SUN_ELEVATION_DEG, "azimuth_deg": DEFAULT_SUN_AZIMUTH_DEG,
               "off_nadir_deg": 0.0, "view_azimuth_deg": 0.0}
KIND_COLOURS_BGR = {"crater": (0, 0, 255), "rock": (0, 255, 255), "mound": (255, 0, 255),
                    "pit": (255, 255, 0)}


def geotiff_tags(frame: GridFrame) -> list[tuple[int, str, int, Any, bool]]:
    """tifffile ``extratags`` georeferencing ``frame`` in the site frame."""
    x0 = -frame.cols * frame.mpp / 2.0
    y0 = frame.rows * frame.mpp / 2.0
    keys = (1, 1, 0, 5,
            1024, 0, 1, 1,  # GTModelType: projected
            1025, 0, 1, 1,  # GTRasterType: pixel is area
            1026, 34737, len(CITATION), 0,  # GTCitation (in GeoAsciiParams)
            3072, 0, 1, 32767,  # ProjectedCSType: user-defined
            3076, 0, 1, 9001)  # ProjLinearUnits: metre
    return [(33550, "d", 3, (frame.mpp, frame.mpp, 0.0), True),
            (33922, "d", 6, (0.0, 0.0, 0.0, x0, y0, 0.0), True),
            (34735, "H", len(keys), keys, True),
            (34737, "s", 0, CITATION, True)]


def _write_tif(path: Path, data: np.ndarray, frame: GridFrame) -> Path:
    return atomic_write_with(path, lambda tmp: tifffile.imwrite(
        tmp, data, photometric="minisblack", extratags=geotiff_tags(frame)))


def _write_png(path: Path, data: np.ndarray) -> Path:
    def write(tmp: Path) -> None:
        if not cv2.imwrite(str(tmp), data):
            raise OSError(f"could not write {path}")
    return atomic_write_with(path, write)


def _write_table(path: Path, table: np.ndarray) -> Path:
    names = table.dtype.names or ()
    cols = np.column_stack([table[n].astype(np.float64) for n in names]) if table.size \
        else np.zeros((0, len(names)))
    # Tables hold millimetre-rounded values (see sample_craters/sample_rocks): 3 decimals
    # reproduce them exactly; anything finer falls back to the shortest exact form.
    exact = all(table.dtype[n] == np.bool_ or np.array_equal(table[n], np.round(table[n], 3))
                for n in names)
    fmt = ["%d" if table.dtype[n] == np.bool_ else ("%.3f" if exact else "%.17g")
           for n in names]
    return atomic_write_with(path, lambda tmp: np.savetxt(
        tmp, cols, fmt=fmt, delimiter=",", header=",".join(names), comments=""))


def _read_table(path: Path, dtype: np.dtype) -> np.ndarray:
    """A CSV table written by ``_write_table``; a bad row is an ``InputError`` naming the
    file and the line (not a NumPy traceback)."""
    names = dtype.names or ()
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, dtype=np.float64)
    except (ValueError, IndexError) as exc:
        detail = " ".join(str(exc).split())[:160]
        raise InputError(f"{path}: not a table of numbers with columns {','.join(names)} "
                         f"({detail})") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text table") from None
    if data.size and data.shape[1] != len(names):
        raise InputError(f"{path}: expected columns {','.join(names)}")
    if data.size and not np.isfinite(data).all():
        row = int(np.nonzero(~np.isfinite(data).all(axis=1))[0][0])
        raise InputError(f"{path}: line {row + 2} holds a value that is not finite")
    out = np.zeros(data.shape[0] if data.size else 0, dtype=dtype)
    for i, n in enumerate(names):
        if out.size:
            out[n] = data[:, i].astype(dtype[n]) if dtype[n] != np.bool_ else data[:, i] != 0
    return out


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"


def _read_png(path: Path) -> np.ndarray | None:
    """A whole PNG (signature and final IEND chunk) read by OpenCV, else None: a truncated
    file is refused before libpng prints its own line on stderr."""
    data = path.read_bytes()
    if data[:8] != _PNG_SIGNATURE or data[-12:] != _PNG_END:
        return None
    return cv2.imread(str(path), cv2.IMREAD_UNCHANGED)


def preview(scene: Scene, image: np.ndarray) -> np.ndarray:
    """BGR image with the truth drawn over: hazard circles coloured by kind, pit outline."""
    out = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    for h in scene.hazards:
        if h.kind == "pit":
            continue
        r = max(round(h.diameter_m / 2.0 / scene.frame.mpp), 2)
        cv2.circle(out, (round(h.col), round(h.row)), r, KIND_COLOURS_BGR[h.kind], 1,
                   cv2.LINE_AA)
    if scene.pit is not None:
        poly = np.rint(scene.pit.outline_px).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(out, [poly], True, KIND_COLOURS_BGR["pit"], 1, cv2.LINE_AA)
    return out


def truth_dict(scene: Scene, sun: dict[str, float]) -> dict[str, Any]:
    """Everything a checker needs, JSON-ready."""
    counts: dict[str, int] = {}
    for h in scene.hazards:
        counts[h.kind] = counts.get(h.kind, 0) + 1
    return {
        "seed": scene.params.seed,
        "sun": sun,
        "frame": {"shape": list(scene.frame.shape), "mpp": scene.frame.mpp,
                  "description": FRAME_DESCRIPTION},
        "params": scene.params.to_dict(),
        "hazard_counts": counts,
        "hazards": [h.to_dict() for h in scene.hazards],
        "pit": None if scene.pit is None else scene.pit.to_dict(),
        "mounds": [{n: float(m[n]) for n in MOUND_DTYPE.names} for m in scene.mounds],
        "rocks": {"count": int(scene.rocks.size), "file": "rocks.csv"},
        "viable_lz_fraction_50m": viable_lz_fraction(scene),
    }


def save_scene(scene: Scene, out_dir: str | Path, image: np.ndarray | None = None,
               sun: dict[str, float] | None = None,
               dtm: OrbitalDTM | None = None) -> dict[str, Path]:
    """Write the scene folder; returns ``{name: path}`` of every file written.

    ``sun`` holds the rendering angles (keys of ``DEFAULT_SUN``); when ``image`` is None it is
    rendered with them. ``dtm``: the orbital DTM product to write (default: ``orbital_dtm``
    of the scene, its noise seeded by the scene's seed).
    """
    sun = {**DEFAULT_SUN, **(sun or {})}
    unknown = set(sun) - set(DEFAULT_SUN)
    if unknown:
        raise InputError(f"unknown sun key(s) {sorted(unknown)}; expected {sorted(DEFAULT_SUN)}")
    if image is None:
        image = render_orbital(scene, sun["elevation_deg"], sun["azimuth_deg"],
                               sun["off_nadir_deg"], sun["view_azimuth_deg"])
    if image.shape != scene.frame.shape or image.dtype != np.uint8:
        raise InputError(f"image must be uint8 of shape {scene.frame.shape}, got "
                         f"{image.dtype} {image.shape}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    f = scene.frame
    paths = {
        "image.png": _write_png(out / "image.png", image),
        "image.tif": _write_tif(out / "image.tif", image, f),
        "elevation.tif": _write_tif(out / "elevation.tif", scene.elevation_m, f),
        "albedo.tif": _write_tif(out / "albedo.tif", scene.albedo, f),
        "hazard_mask.png": _write_png(out / "hazard_mask.png",
                                      scene.hazard_mask.astype(np.uint8) * 255),
        "rocks.csv": _write_table(out / "rocks.csv", scene.rocks),
        "craters.csv": _write_table(out / "craters.csv", scene.craters),
        "params.json": atomic_write_json(out / "params.json", scene.params.to_dict()),
        "truth.json": atomic_write_json(out / "truth.json", truth_dict(scene, sun)),
        "preview.png": _write_png(out / "preview.png", preview(scene, image)),
    }
    d = dtm if dtm is not None else orbital_dtm(scene)
    paths["dtm.tif"] = _write_tif(out / "dtm.tif", d.elevation_m, d.frame)
    paths["dtm.json"] = atomic_write_json(out / "dtm.json", d.metadata())
    return paths


def load_scene(scene_dir: str | Path) -> tuple[Scene, np.ndarray, dict[str, Any]]:
    """Read a folder written by ``save_scene``: ``(scene, image, truth_metadata)``."""
    d = Path(scene_dir)
    needed = ("params.json", "truth.json", "elevation.tif", "albedo.tif", "image.png",
              "hazard_mask.png", "rocks.csv", "craters.csv")
    missing = [n for n in needed if not (d / n).is_file()]
    if missing:
        raise InputError(f"scene folder {d} lacks {', '.join(missing)} (write it with "
                         f"'rover-mission scene')")
    try:
        params = SceneParams.from_dict(json.loads((d / "params.json").read_text()))
        meta = json.loads((d / "truth.json").read_text())
    except (json.JSONDecodeError, TypeError) as exc:
        raise InputError(f"scene folder {d}: bad params.json/truth.json ({exc})") from None
    frame = params.frame
    try:
        elev = tifffile.imread(d / "elevation.tif")
        albedo = tifffile.imread(d / "albedo.tif")
    except (tifffile.TiffFileError, ValueError, OSError) as exc:
        raise InputError(f"scene folder {d}: elevation.tif/albedo.tif unreadable "
                         f"({' '.join(str(exc).split())[:120]})") from None
    image = _read_png(d / "image.png")
    mask = _read_png(d / "hazard_mask.png")
    for name, arr in (("elevation.tif", elev), ("albedo.tif", albedo), ("image.png", image),
                      ("hazard_mask.png", mask)):
        if arr is None or arr.shape != frame.shape:
            raise InputError(f"{d / name}: expected a {frame.shape} raster")
    try:
        mounds = np.zeros(len(meta["mounds"]), dtype=MOUND_DTYPE)
        for i, m in enumerate(meta["mounds"]):
            mounds[i] = tuple(m[n] for n in MOUND_DTYPE.names)
        hazards = [Hazard.from_dict(h) for h in meta["hazards"]]
        pit = None if meta["pit"] is None else PitTruth.from_dict(meta["pit"])
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise InputError(f"{d / 'truth.json'}: not a scene's truth ({type(exc).__name__}: "
                         f"{' '.join(str(exc).split())[:120]})") from None
    scene = Scene(params=params, frame=frame, elevation_m=elev.astype(np.float32, copy=False),
                  albedo=albedo.astype(np.float32, copy=False),
                  hazards=hazards,
                  rocks=_read_table(d / "rocks.csv", ROCK_DTYPE),
                  pit=pit,
                  hazard_mask=mask > 0, craters=_read_table(d / "craters.csv", CRATER_DTYPE),
                  mounds=mounds)
    return scene, image, meta
