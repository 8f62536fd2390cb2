"""One run: scene or image -> plan -> drive -> report, the pipeline every study shares.

A ``RunSpec`` says what to run: where the image comes from (``BuiltinScene``: the synthetic
scene rendered under a sun and a view; ``GivenImage``: an image and its scale, with the truth
scene behind it when there is one), the mission config and planner seed, and the drive
(``SimOptions``: hidden rocks, their draw seed, ``SimConfig`` overrides; ``None``: plan only).

``run_once`` runs the stages in order, each timed into ``RunResult.timings_s``:

- ``scene``: generate the scene (``scene_s``) and render its image (``render_s``);
- ``plan``: ``planner.mission.plan_mission`` on the image (``plan_s``);
- ``setup``: the mission's inputs (for a real image, its terrain: ``terrain_s``) and the
  MuJoCo arena (``setup_s``);
- ``sim``: the drive (``sim_s``); then the replay if asked (``replay_s``).

``RunResult.stage`` names the stage running (``done`` when all ran), and every product is
stored as soon as it exists, so a caller that passes its own ``RunResult`` keeps what was done
when a stage raises (an ``InputError``, a timeout raised into the thread). A ``RunResult``
given with its scene, image or plan already set skips the stages that made them (a cache of
plans). ``on_stage(name, result)`` is called after each stage: a command writes plan.json
there, before the drive. ``drive`` is the setup and sim stages on ready ``MissionInputs``, for
a route that did not come from a ``Plan``.
"""

from __future__ import annotations

import dataclasses
import tempfile
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.config import MissionConfig
from planner.core.errors import InputError
from planner.core.illumination import DEFAULT_SUN_AZIMUTH_DEG, DEFAULT_SUN_ELEVATION_DEG

if TYPE_CHECKING:  # the heavy modules load when a stage runs, not on import
    from planner.core.georef import GeoRef
    from planner.mission import Plan
    from planner.terrain import Terrain
    from sim.episode import MissionInputs, MissionResult, SimConfig, SimReport
    from sim.scene import Scene, SceneParams
    from sim.scene.cache import SceneCache

STAGES = ("scene", "plan", "setup", "sim")
# SimConfig fields that are configs of their own: not scalar overrides.
_NESTED_SIM = ("follower", "sensor", "local_map", "local_planner", "recovery")


@dataclass(frozen=True)
class BuiltinScene:
    """The built-in synthetic scene (``sim.scene.SceneParams``) and the view of its orbital
    image. Angles deg, azimuths clockwise from north."""

    params: SceneParams | None = None  # None: the default scene (seed 0)
    sun_elevation_deg: float = DEFAULT_SUN_ELEVATION_DEG
    sun_azimuth_deg: float = DEFAULT_SUN_AZIMUTH_DEG
    off_nadir_deg: float = 0.0
    view_azimuth_deg: float = 0.0

    def scene_params(self) -> SceneParams:
        from sim.scene import SceneParams

        return SceneParams() if self.params is None else self.params


@dataclass(frozen=True, eq=False)
class GivenImage:
    """An orbital image (2-D) at ``mpp`` m/px, with its illumination when known (its metadata).
    ``scene``: the truth behind it, if any (a rendered scene): the drive uses its terrain and
    rocks. Without one, the terrain is the DEM at ``dem_path``, else photoclinometry of the
    image under the given sun, and the only rocks are the hidden ones."""

    image: np.ndarray
    mpp: float
    sun_elevation_deg: float | None = None
    sun_azimuth_deg: float | None = None
    source: str = "array"
    scene: Scene | None = None
    dem_path: str | None = None
    georef: GeoRef | None = None  # the file's CRS and transform (planner.core.georef)


@dataclass(frozen=True)
class SimOptions:
    """The drive: ``hidden_rocks`` put on the route, drawn with ``seed``; ``overrides``:
    scalar ``sim.episode.SimConfig`` fields."""

    hidden_rocks: int = 3
    seed: int = 0
    overrides: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class RunSpec:
    """What one run does. ``seed``: the planner's (LZ sampling, SA); ``pit_center_px``: an
    optional ``(col, row)`` hint; ``sim``: None to stop after planning; ``scene_cache``: see
    ``sim.scene.cache``."""

    source: BuiltinScene | GivenImage = field(default_factory=BuiltinScene)
    mission: MissionConfig = field(default_factory=MissionConfig)
    seed: int = 0
    pit_center_px: tuple[float, float] | None = None
    sim: SimOptions | None = field(default_factory=SimOptions)
    # The built-in scene's disk cache (``sim.scene.cache``): a folder, "off", or None for the
    # default (the environment's, else ~/.cache/rover-mission). Not part of what is run.
    scene_cache: str | None = None


@dataclass
class RunResult:
    """What a run made, filled stage by stage (see the module doc)."""

    stage: str = "start"
    scene: Scene | None = None
    image: np.ndarray | None = None
    plan: Plan | None = None
    inputs: MissionInputs | None = None
    mission: MissionResult | None = None
    replay: Path | None = None
    timings_s: dict[str, float] = field(default_factory=dict)

    @property
    def report(self) -> SimReport | None:
        """The drive's ``SimReport``, or None before the drive ended."""
        return None if self.mission is None else self.mission.report


StageHook = Callable[[str, RunResult], None]


def sim_config(overrides: Mapping[str, Any], name: str = "[sim]") -> SimConfig:
    """``sim.episode.SimConfig`` with scalar ``overrides`` (lists become tuples); ``InputError``
    naming ``name`` on an unknown field, a nested one, or an out-of-range value."""
    from sim.episode import SimConfig

    fields = {f.name for f in dataclasses.fields(SimConfig)}
    kw: dict[str, Any] = {}
    for k, v in overrides.items():
        if k not in fields or k in _NESTED_SIM:
            known = sorted(n for n in fields if n not in _NESTED_SIM)
            raise InputError(f"{name}: unknown or nested key {k!r}; known: {', '.join(known)}")
        kw[k] = tuple(v) if isinstance(v, list) else v
    try:
        return SimConfig(**kw)
    except TypeError as exc:
        raise InputError(f"{name}: {exc}") from None


def build_scene(source: BuiltinScene, cache: SceneCache | None = None) -> Scene:
    """The scene of ``source`` (``sim.scene.generate_scene``; validates its parameters), read
    from the scene cache when it holds it (``cache``; None: the default one,
    ``sim.scene.cache``)."""
    from sim.scene.cache import SceneCache

    return (cache or SceneCache.from_option(None)).scene(source.scene_params())


def render_image(scene: Scene, source: BuiltinScene, cache: SceneCache | None = None
                 ) -> np.ndarray:
    """The orbital image of ``scene`` under ``source``'s sun and view (through the cache)."""
    from sim.scene.cache import SceneCache

    return (cache or SceneCache.from_option(None)).image(
        scene, source.sun_elevation_deg, source.sun_azimuth_deg, source.off_nadir_deg,
        source.view_azimuth_deg)


class _Stage:
    """Context manager: mark ``result.stage`` and time the block into ``timings_s[key]``."""

    def __init__(self, result: RunResult, stage: str, key: str | None = None) -> None:
        self.result, self.key = result, key
        result.stage = stage

    def __enter__(self) -> _Stage:
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> bool:
        if exc_type is None and self.key is not None:
            self.result.timings_s[self.key] = time.perf_counter() - self.t0
        return False


def _scene_stage(spec: RunSpec, r: RunResult, log: Callable[[str], None] | None) -> None:
    src = spec.source
    if isinstance(src, GivenImage):
        r.stage = "scene"
        if r.image is None:
            r.image = src.image
        if r.scene is None:
            r.scene = src.scene
        return
    cache = None
    if r.scene is None or r.image is None:
        from sim.scene.cache import SceneCache

        cache = SceneCache.from_option(spec.scene_cache)
    if r.scene is None:
        with _Stage(r, "scene", "scene_s"):
            r.scene = build_scene(src, cache)
    if r.image is None:
        with _Stage(r, "scene", "render_s"):
            r.image = render_image(r.scene, src, cache)
        if log is not None:
            p = r.scene.params
            log(f"scene: built-in, seed {p.seed}, {p.extent_m:g} m at {p.mpp:g} m/px; image "
                f"under sun elevation {src.sun_elevation_deg:g} deg, azimuth "
                f"{src.sun_azimuth_deg:g} deg")
    r.stage = "scene"


def _plan_stage(spec: RunSpec, r: RunResult, log: Callable[[str], None] | None,
                progress: bool) -> None:
    from planner.core.illumination import Illumination
    from planner.mission import plan_mission

    r.stage = "plan"
    if r.plan is not None:
        return
    src = spec.source
    if isinstance(src, GivenImage):
        mpp, source = float(src.mpp), src.source
    else:
        mpp, source = float(r.scene.frame.mpp), "builtin"
    # The image's sun as its metadata gives it (both angles; an unknown one is estimated by
    # detect_site); a built-in scene's image carries the sun it was rendered under.
    mission = spec.mission
    if src.sun_elevation_deg is not None or src.sun_azimuth_deg is not None:
        mission = mission.replace(illumination=Illumination(src.sun_elevation_deg,
                                                            src.sun_azimuth_deg))
    refine = None
    if isinstance(src, BuiltinScene):
        from sim.scene.cache import SceneCache

        # The built-in scene's DTM refined by its image's shading, like the scene and image,
        # is made once per machine (a memo keyed by its inputs: the plan is the same).
        cache = SceneCache.from_option(spec.scene_cache)
        refine = cache.refined_terrain if cache.enabled else None
    with _Stage(r, "plan", "plan_s"):
        terrain = _planning_terrain(src, r, mpp, mission, spec.scene_cache)
        r.plan = plan_mission(r.image, mpp, mission, pit_center_px=spec.pit_center_px,
                              seed=spec.seed, progress=progress, log=log, source=source,
                              terrain=terrain, refine=refine)


def _planning_terrain(src: BuiltinScene | GivenImage, r: RunResult, mpp: float,
                      mission: MissionConfig, scene_cache: str | None = None
                      ) -> Terrain | None:
    """The orbital DTM the planner is given: a built-in scene's DTM product (made like a NAC
    stereo DTM from its surface, never the truth grid itself), a given image's ``--dem``, or
    none (a given image is then planned on photoclinometry when its sun is known)."""
    from planner.core.frames import GridFrame
    from planner.terrain import load_terrain, terrain_from_dem

    if mission.terrain.source == "none":
        return None
    if isinstance(src, GivenImage):
        if src.dem_path is None:
            return None
        # placed by its georeference when it has one, as the drive's terrain is
        return load_terrain(src.dem_path, GridFrame(r.image.shape[:2], mpp), src.georef)
    from sim.scene.cache import SceneCache

    d = SceneCache.from_option(scene_cache).dtm(r.scene)  # a cached scene's, read back
    return terrain_from_dem(d.elevation_m, d.frame.mpp, r.scene.frame, d.description)


def _terrain(src: GivenImage, r: RunResult) -> tuple[np.ndarray, str]:
    """Terrain for a plan on an image with no truth scene: the DEM, else photoclinometry."""
    from planner.orbital.dem import describe_source, read_dem
    from planner.orbital.photoclinometry import photoclinometry

    image = np.asarray(r.image)
    if src.dem_path is not None:
        dem = read_dem(src.dem_path, image.shape[:2], float(src.mpp), src.georef)
        return dem.elevation_m, describe_source("dem", path=src.dem_path, note=dem.note)
    if src.sun_elevation_deg is None or src.sun_azimuth_deg is None:
        raise InputError("a run on an image with no truth scene needs terrain: a DEM, or the "
                         "sun elevation and azimuth of the image for photoclinometry")
    elev = photoclinometry(image, float(src.mpp), src.sun_elevation_deg, src.sun_azimuth_deg)
    return elev, describe_source("photoclinometry", sun_elevation_deg=src.sun_elevation_deg,
                                 sun_azimuth_deg=src.sun_azimuth_deg)


def _inputs(spec: RunSpec, r: RunResult) -> MissionInputs:
    from sim.episode import inputs_from_plan, inputs_from_terrain

    if r.scene is not None:
        return inputs_from_plan(r.plan, r.scene)
    src = spec.source
    assert isinstance(src, GivenImage)  # a built-in source always has its scene by now
    t0 = time.perf_counter()
    elev, terrain = _terrain(src, r)
    r.timings_s["terrain_s"] = time.perf_counter() - t0
    return inputs_from_terrain(r.plan, elev, terrain)


def drive(inputs: MissionInputs, sim: SimOptions, result: RunResult | None = None, *,
          log: Callable[[str], None] | None = None,
          on_stage: StageHook | None = None) -> RunResult:
    """The setup and sim stages: ``sim.episode.Mission`` on ``inputs`` (``MissionInputs``)
    with ``sim``'s hidden rocks, draw seed and overrides; ``log`` gets the drive's progress."""
    r = result if result is not None else RunResult()
    r.stage = "setup"
    _drive(inputs, sim, r, log, on_stage, time.perf_counter())
    return r


def _drive(inputs: MissionInputs, sim: SimOptions, r: RunResult, log: Callable[[str], None] | None,
           on_stage: StageHook | None, t_setup0: float) -> None:
    """Setup (timed from ``t_setup0``: building the inputs is part of it) and the drive."""
    from sim.episode import Mission

    r.inputs = inputs
    mission = Mission(inputs, hidden_rocks=sim.hidden_rocks, seed=sim.seed,
                      config=sim_config(sim.overrides))
    r.timings_s["setup_s"] = time.perf_counter() - t_setup0
    _hook(on_stage, "setup", r)
    with _Stage(r, "sim", "sim_s"):
        r.mission = mission.run(progress=log)
    _hook(on_stage, "sim", r)


def _hook(on_stage: StageHook | None, name: str, r: RunResult) -> None:
    if on_stage is not None:
        on_stage(name, r)


def run_once(spec: RunSpec, result: RunResult | None = None, *,
             log: Callable[[str], None] | None = None, progress: bool = False,
             on_stage: StageHook | None = None, replay_to: str | Path | None = None,
             products_to: str | Path | None = None) -> RunResult:
    """Run ``spec``'s stages (see the module doc) into ``result`` (a new one if None).

    ``log``: stage lines, the planner's and the drive's progress messages; ``progress``: the
    planner's progress bars. ``replay_to``: write the rerun replay (``.rrd``) there at the end
    (the plan, and the drive if there was one). ``products_to``: write the GIS products there
    (``planner.products.write_products``: GeoTIFFs, plan.gpkg with the driven track,
    route.geojson, in the image's CRS). Raises what a stage raises (``InputError`` when
    no plan can be made, saying why); ``result`` then holds what was done."""
    r = result if result is not None else RunResult()
    _scene_stage(spec, r, log)
    _hook(on_stage, "scene", r)
    _plan_stage(spec, r, log, progress)
    _hook(on_stage, "plan", r)
    if spec.sim is not None:
        r.stage = "setup"
        t0 = time.perf_counter()
        inputs = r.inputs if r.inputs is not None else _inputs(spec, r)
        _drive(inputs, spec.sim, r, log, on_stage, t0)
    if replay_to is not None:
        t0 = time.perf_counter()
        r.replay = record_replay(r, replay_to)
        r.timings_s["replay_s"] = time.perf_counter() - t0
    if products_to is not None:
        from planner.products import write_products

        track = None if r.mission is None else np.column_stack(
            [r.mission.steps.x_m, r.mission.steps.y_m])
        write_products(products_to, r.plan, getattr(spec.source, "georef", None), track, log=log)
    r.stage = "done"
    return r


def record_replay(result: RunResult, path: str | Path, recording_id: str | None = None) -> Path:
    """The run's rerun replay (``sim.replay.record_mission``): the plan, the truth scene when
    there is one, and the drive when it ran. ``recording_id``: the plan's (see
    ``sim.replay.plan_recording_id``) so that the plan's and the drive's replays merge."""
    from sim.replay import record_mission

    if result.plan is None or result.image is None:
        raise InputError("replay: the run made no plan to record")
    return record_mission(path, result.plan, result.image, result.scene, result.mission,
                          recording_id=recording_id)


def replay_bytes(result: RunResult) -> bytes:
    """The replay as bytes (a worker may not share the caller's disk)."""
    with tempfile.TemporaryDirectory(prefix="run-rrd-") as d:
        return record_replay(result, Path(d) / "replay.rrd").read_bytes()
