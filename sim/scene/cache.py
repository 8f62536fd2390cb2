"""A disk cache of built-in scenes and their orbital images, keyed by what defines them.

A campaign repeats scenes (every plan and hidden-rock draw of a scene seed shares it) and a
command line user repeats the default scene; building one takes seconds (terrain, craters,
rocks) and rendering it one more. Here each scene is built once per key and read back in
milliseconds by any process that shares the folder (the workers of one machine): the arrays are
memory-mapped read-only, so workers on one machine share their pages.

Key: SHA-256 of the ``SceneParams`` (as JSON), the code version (the source text of
``sim/scene`` and ``planner/core``, which the generator and renderer run) and the versions of
the numerical libraries whose results it depends on (NumPy's random streams, SciPy, OpenCV,
numba). Any change to either gives a new key; stale entries are never read. An image's key adds
the rendering angles to its scene's.

Layout: ``<root>/scenes/<key>/`` holds ``*.npy`` arrays and ``meta.json`` (params, hazards,
pit), built in a temporary folder and renamed into place (atomic: a reader sees a whole entry
or none; when two processes build the same entry, the first rename wins and the other's copy
is dropped: both are identical). Images are ``<root>/scenes/<key>/image-<render key>.npy``
and orbital DTM products ``dtm-<params key>.npz``, each written atomically; the planner's DTM
refined by the image's shading (``refined_terrain``, a memo of a pure function keyed by its
inputs' bytes) is ``<root>/terrain/refined-<key>.npz``. An entry that cannot be read is
rebuilt.

Root: the ``ROVER_MISSION_SCENE_CACHE`` environment variable (a folder, or ``off`` to disable),
else ``$XDG_CACHE_HOME/rover-mission`` (``~/.cache/rover-mission``). A default-size scene takes
about 60 MB (elevation and albedo float32, masks, tables) plus 6.5 MB per image.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
import uuid
import weakref
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.core.atomic import atomic_path
from planner.core.errors import InputError
from planner.core.frames import GridFrame
from sim.scene.dtm import DTMParams, OrbitalDTM, orbital_dtm
from sim.scene.generate import Hazard, Scene, SceneParams, generate_scene
from sim.scene.pit import PitTruth
from sim.scene.render import render_orbital

if TYPE_CHECKING:
    from planner.core.illumination import Illumination
    from planner.terrain import Terrain

ENV_VAR = "ROVER_MISSION_SCENE_CACHE"
OFF = ("off", "none", "0", "false", "no")
FORMAT_VERSION = 1  # of the entry layout below
_ARRAYS = ("elevation_m", "albedo", "hazard_mask", "rocks", "craters", "mounds")
_MMAP = ("elevation_m", "albedo", "hazard_mask")  # the big ones; tables are read whole
_SOURCE_DIRS = ("sim/scene", "planner/core")
_code_version: str | None = None
_planner_code_version: str | None = None
# Scenes this module made or read back: only their images may come from the cache (a scene
# built or edited elsewhere has the same params but maybe not the same content).
_FROM_CACHE: weakref.WeakSet[Scene] = weakref.WeakSet()


def code_version() -> str:
    """Hash of the source the scene generator and renderer run, and of the numerical library
    versions (computed once per process)."""
    global _code_version
    if _code_version is None:
        import cv2
        import numba
        import scipy

        root = Path(__file__).resolve().parents[2]
        h = hashlib.sha256()
        for d in _SOURCE_DIRS:
            for f in sorted((root / d).glob("*.py")):
                h.update(f.relative_to(root).as_posix().encode())
                h.update(f.read_bytes())
        h.update(f"numpy {np.__version__} scipy {scipy.__version__} cv2 {cv2.__version__} "
                 f"numba {numba.__version__} format {FORMAT_VERSION}".encode())
        _code_version = h.hexdigest()
    return _code_version


def planner_code_version() -> str:
    """Hash of the planner's terrain code (what a refined DTM is made by) and of the numerical
    library versions, with ``code_version``'s (computed once per process)."""
    global _planner_code_version
    if _planner_code_version is None:
        root = Path(__file__).resolve().parents[2]
        h = hashlib.sha256(code_version().encode())
        for f in sorted([*(root / "planner/terrain").glob("*.py"),
                         *(root / "planner/orbital").glob("photoclinometry*.py"),
                         root / "planner/orbital/dem.py"]):
            h.update(f.relative_to(root).as_posix().encode())
            h.update(f.read_bytes())
        _planner_code_version = h.hexdigest()
    return _planner_code_version


def _digest(obj: Any) -> str:
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def scene_key(params: SceneParams) -> str:
    """The cache key of the scene ``params`` builds with this code."""
    return _digest({"params": params.to_dict(), "code": code_version()})


def render_key(sun_elevation_deg: float, sun_azimuth_deg: float, off_nadir_deg: float = 0.0,
               view_azimuth_deg: float = 0.0) -> str:
    """The key of an image of a scene (``render_orbital``'s angles, its other defaults)."""
    return _digest({"sun_elevation_deg": float(sun_elevation_deg),
                    "sun_azimuth_deg": float(sun_azimuth_deg),
                    "off_nadir_deg": float(off_nadir_deg),
                    "view_azimuth_deg": float(view_azimuth_deg)})[:16]


def default_root() -> Path | None:
    """The cache folder from the environment (None: caching off)."""
    env = os.environ.get(ENV_VAR)
    if env is not None:
        return None if env.strip().lower() in OFF or not env.strip() else Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "rover-mission"


@dataclass
class CacheStats:
    """What a cache did in this process: hits and builds of scenes and of their images and
    DTM products (counted together), seconds spent."""

    scene_hits: int = 0
    scene_builds: int = 0
    image_hits: int = 0
    image_builds: int = 0
    load_s: float = 0.0
    build_s: float = 0.0


class SceneCache:
    """Scenes and images on disk under ``root`` (None: no cache, every call builds)."""

    def __init__(self, root: str | Path | None) -> None:
        self.root = None if root is None else Path(root).expanduser()
        self.stats = CacheStats()

    @classmethod
    def from_option(cls, value: str | Path | None) -> SceneCache:
        """A cache from a command-line value: a folder, ``off``, or None (the default)."""
        if value is None:
            return cls(default_root())
        if str(value).strip().lower() in OFF:
            return cls(None)
        if not str(value).strip():
            raise InputError("--scene-cache: expected a folder or 'off'")
        return cls(value)

    @property
    def enabled(self) -> bool:
        return self.root is not None

    def _dir(self, key: str) -> Path:
        assert self.root is not None
        return self.root / "scenes" / key

    # -- scenes -------------------------------------------------------------------------------

    def scene(self, params: SceneParams | None = None) -> Scene:
        """The scene of ``params`` (default scene if None): read back, or built and stored."""
        scene = self._scene(params or SceneParams())
        _FROM_CACHE.add(scene)
        return scene

    def _scene(self, params: SceneParams) -> Scene:
        if self.root is None:
            return self._build(params)
        params.validate()  # bad input is reported as such, never looked up
        d = self._dir(scene_key(params))
        if d.is_dir():
            t0 = time.perf_counter()
            scene = _read_scene(d, params)
            if scene is not None:
                self.stats.scene_hits += 1
                self.stats.load_s += time.perf_counter() - t0
                scene.timings_s = {"cache_load": time.perf_counter() - t0}
                return scene
            shutil.rmtree(d, ignore_errors=True)  # unreadable: rebuild it
        scene = self._build(params)
        _write_scene(d, scene)
        return scene

    def _build(self, params: SceneParams) -> Scene:
        t0 = time.perf_counter()
        scene = generate_scene(params)
        self.stats.scene_builds += 1
        self.stats.build_s += time.perf_counter() - t0
        return scene

    # -- images -------------------------------------------------------------------------------

    def image(self, scene: Scene, sun_elevation_deg: float, sun_azimuth_deg: float,
              off_nadir_deg: float = 0.0, view_azimuth_deg: float = 0.0) -> np.ndarray:
        """``render_orbital(scene, ...)`` read back, or rendered and stored (read-only). Only
        for a scene this cache gave (``scene()``); any other is rendered, never looked up."""
        angles = (sun_elevation_deg, sun_azimuth_deg, off_nadir_deg, view_azimuth_deg)
        if self.root is None or scene not in _FROM_CACHE:
            return self._render(scene, angles)
        path = self._dir(scene_key(scene.params)) / f"image-{render_key(*angles)}.npy"
        if path.is_file():
            t0 = time.perf_counter()
            try:
                img = np.load(path, mmap_mode="r")
                if img.shape == scene.frame.shape and img.dtype == np.uint8:
                    self.stats.image_hits += 1
                    self.stats.load_s += time.perf_counter() - t0
                    return img
            except (OSError, ValueError):
                pass
        img = self._render(scene, angles)
        try:
            with atomic_path(path) as tmp:
                np.save(tmp, img)
        except OSError:
            pass  # a cache that cannot be written is only slower
        return img

    # -- the orbital DTM product -------------------------------------------------------------

    def dtm(self, scene: Scene, params: DTMParams | None = None) -> OrbitalDTM:
        """``sim.scene.dtm.orbital_dtm(scene, params)`` (its default noise seed) read back, or
        made and stored. Only for a scene this cache gave, like ``image``."""
        p = params or DTMParams()
        if self.root is None or scene not in _FROM_CACHE:
            return orbital_dtm(scene, p)
        p.validate()
        path = self._dir(scene_key(scene.params)) / f"dtm-{_digest(asdict(p))[:16]}.npz"
        if path.is_file():
            try:
                with np.load(path) as z:
                    d = OrbitalDTM(z["elevation_m"], GridFrame(
                        tuple(int(v) for v in z["shape"]), float(z["post_m"]),
                        tuple(float(v) for v in z["center_xy_m"])), p, int(z["seed"]))
                self.stats.image_hits += 1
                return d
            except (OSError, ValueError, KeyError):
                pass
        d = orbital_dtm(scene, p)
        self.stats.image_builds += 1
        try:
            with atomic_path(path) as tmp:
                np.savez(tmp, elevation_m=d.elevation_m, shape=np.array(d.frame.shape),
                         post_m=np.float64(d.frame.mpp),
                         center_xy_m=np.array(d.frame.center_xy_m, np.float64),
                         seed=np.int64(d.seed))
        except OSError:
            pass
        return d

    # -- the planner's refined DTM -----------------------------------------------------------

    def refined_terrain(self, dem: Terrain, image: np.ndarray, illumination: Illumination,
                        split_m: float, window_px: tuple[int, int, int, int]) -> Terrain:
        """``planner.terrain.refine_with_shading(dem, image, ...)`` read back, or made and
        stored: a memo keyed by the bytes of the DTM and the image, the sun, the split, the
        window and the planner's terrain code (``planner_code_version``), so any input gives
        its own entry and the plan made on it is the same byte for byte. Its signature is
        ``planner.mission.RefineFn``'s (``plan_mission(refine=...)``)."""
        from planner.terrain import Terrain, refine_with_shading

        if self.root is None:
            return refine_with_shading(dem, image, illumination, split_m, window_px)
        z, img = np.ascontiguousarray(dem.elevation_m), np.ascontiguousarray(image)
        h = hashlib.sha256(planner_code_version().encode())
        for a in (z, img):
            h.update(f"{a.dtype.str}{a.shape}".encode())
            h.update(memoryview(a).cast("B"))
        h.update(json.dumps([dem.kind, dem.source, dem.trust, dem.frame.shape, dem.frame.mpp,
                             list(dem.frame.center_xy_m), illumination.sun_elevation_deg,
                             illumination.sun_azimuth_deg, float(split_m),
                             [int(v) for v in window_px]]).encode())
        path = self.root / "terrain" / f"refined-{h.hexdigest()[:32]}.npz"
        if path.is_file():
            t0 = time.perf_counter()
            try:
                with np.load(path) as f:
                    out = Terrain(f["elevation_m"], dem.frame, str(f["kind"]), str(f["source"]),
                                  str(f["trust"]))
                self.stats.image_hits += 1
                self.stats.load_s += time.perf_counter() - t0
                return out
            except (OSError, ValueError, KeyError, InputError):
                pass  # damaged: made again below
        t0 = time.perf_counter()
        out = refine_with_shading(dem, image, illumination, split_m, window_px)
        self.stats.image_builds += 1
        self.stats.build_s += time.perf_counter() - t0
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with atomic_path(path) as tmp:
                np.savez(tmp, elevation_m=out.elevation_m, kind=np.str_(out.kind),
                         source=np.str_(out.source), trust=np.str_(out.trust))
        except OSError:
            pass  # a cache that cannot be written is only slower
        return out

    def _render(self, scene: Scene, angles: tuple[float, float, float, float]) -> np.ndarray:
        t0 = time.perf_counter()
        img = render_orbital(scene, *angles)
        self.stats.image_builds += 1
        self.stats.build_s += time.perf_counter() - t0
        return img


def _write_scene(d: Path, scene: Scene) -> None:
    """Write the entry into a temporary folder, then rename it into place (see the module
    doc); any error leaves no entry behind."""
    tmp = d.parent / f".tmp-{d.name}-{uuid.uuid4().hex[:8]}"
    try:
        tmp.mkdir(parents=True)
        for name in _ARRAYS:
            np.save(tmp / f"{name}.npy", np.ascontiguousarray(getattr(scene, name)))
        meta = {"format": FORMAT_VERSION, "params": scene.params.to_dict(),
                "hazards": [h.to_dict() for h in scene.hazards],
                "pit": None if scene.pit is None else scene.pit.to_dict()}
        (tmp / "meta.json").write_text(json.dumps(meta, allow_nan=False), encoding="utf-8")
        try:
            os.rename(tmp, d)
        except OSError:
            if not d.is_dir():  # not lost to a concurrent writer of the same entry
                raise
    except OSError:
        pass  # a cache that cannot be written is only slower
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _read_scene(d: Path, params: SceneParams) -> Scene | None:
    """The scene stored in ``d``, or None when the entry is damaged or not this scene's."""
    try:
        meta = json.loads((d / "meta.json").read_text(encoding="utf-8"))
        if meta.get("format") != FORMAT_VERSION or meta.get("params") != json.loads(
                json.dumps(params.to_dict())):
            return None
        arr = {n: np.load(d / f"{n}.npy", mmap_mode="r" if n in _MMAP else None)
               for n in _ARRAYS}
        frame = params.frame
        if any(arr[n].shape != frame.shape for n in _MMAP):
            return None
        return Scene(params=params, frame=frame, elevation_m=arr["elevation_m"],
                     albedo=arr["albedo"], hazards=[Hazard.from_dict(h) for h in meta["hazards"]],
                     rocks=arr["rocks"], pit=None if meta["pit"] is None
                     else PitTruth.from_dict(meta["pit"]), hazard_mask=arr["hazard_mask"],
                     craters=arr["craters"], mounds=arr["mounds"])
    except (OSError, ValueError, KeyError, TypeError, InputError):
        return None
