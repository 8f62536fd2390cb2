"""The facade, open at every stage: the paper's pipeline end to end, and each half alone.

``detect_site(image, mpp, illumination, params) -> SiteMap`` (``planner.site``) runs the
orbital stages (hazards, pit); ``site_from_masks`` makes a site from a caller's own maps.
``plan_on_map(site, config, seed, terrain=...) -> Plan`` plans on any site: terrain layers
(slope, step, walls; ``planner.terrain``) -> configuration spaces -> LZ candidates -> goal
sites (vantages or the nearest rim; ``planner.goals``) -> costmap -> the optimiser named in
the config (looked up in ``planner.optimize.registry``) -> waypoints. ``planning_space`` stops
before the optimiser and gives the solution space a study can run its own optimisers on.
``plan_mission(image, mpp, mission, terrain=...)`` is ``plan_on_map(detect_site(...))``; when
no terrain is given it estimates one by photoclinometry from the image (when the sun is known)
and says so in the plan's notes. Each stage is its own module, plain data in and out.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner.candidates import Candidates, classify, sample_band
from planner.config import MissionConfig
from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.core.illumination import Illumination
from planner.costmap import Layer, ObstacleLayer, compose
from planner.cspace import lander_cspace, rover_cspace
from planner.goals import GoalSites, goal_sites, rim_goal_cells
from planner.objective import Objective, make_objective
from planner.optimize.registry import get_optimizer
from planner.optimize.space import SolutionSpace, build_space
from planner.plan import Plan
from planner.plan_io import PLAN_SCHEMA_VERSION
from planner.site import Log, SiteMap, detect_site, site_from_masks, stage
from planner.terrain import (
    Terrain,
    TerrainLayers,
    refine_with_shading,
    terrain_from_image,
    terrain_layers,
)
from planner.terrain import cost_layers as terrain_cost_layers

__all__ = ["PLAN_SCHEMA_VERSION", "Plan", "PlanningSpace", "SiteMap", "Terrain", "detect_site",
           "plan_mission", "plan_on_map", "planning_space", "rim_goal_cells", "site_from_masks"]


@dataclass(frozen=True)
class PlanningSpace:
    """Everything ``plan_on_map`` makes from a site before its optimiser runs."""

    site: SiteMap
    lander_obstacle: np.ndarray  # bool lander C-space (True = an LZ centre there is unsafe)
    rover_obstacle: np.ndarray  # bool: impassable for the rover (C-space and terrain limits)
    candidates: Candidates
    rim_goals_rc: np.ndarray  # (G, 2) int64 goal sites
    costmap: np.ndarray
    objective: Objective
    space: SolutionSpace
    timings_s: dict[str, float]
    terrain: TerrainLayers | None = None
    goals: GoalSites | None = None
    notes: tuple[str, ...] = ()


def _terrain_note(terrain: Terrain | None, cfg: MissionConfig) -> str:
    if cfg.terrain.source == "none":
        return "terrain: not used (terrain.source = 'none'): planned on the hazard map alone"
    if terrain is None:
        return ("terrain: none (no DTM given, and photoclinometry needs the sun's elevation "
                "and azimuth): slopes unknown, planned on the hazard map alone")
    return f"terrain: {terrain.describe()}"


def planning_space(site: SiteMap, config: MissionConfig | None = None, seed: int = 0, *,
                   terrain: Terrain | None = None, log: Log | None = None) -> PlanningSpace:
    """Terrain layers, C-spaces, LZ candidates (drawn with ``seed``), goal sites, costmap and
    the solution space of ``site``; ``terrain`` is the elevation to plan on (None: the hazard
    map alone). Raises ``InputError`` when the band misses the image, no LZ is viable or no
    goal site is left, saying why (and, for the rim, what would open it)."""
    cfg = config or MissionConfig()
    mpp = site.frame.mpp
    t: dict[str, float] = {}
    notes = [_terrain_note(terrain, cfg)]
    layers = None
    if terrain is not None and cfg.terrain.source != "none":
        if terrain.frame.shape != site.frame.shape:
            raise InputError(f"terrain grid {terrain.frame.shape} is not the site's "
                             f"{site.frame.shape}")
        with stage(t, "terrain", log):
            layers = terrain_layers(terrain, cfg)
    occupancy = site.occupancy if layers is None else site.occupancy | layers.wall
    with stage(t, "cspace", log):
        lander_obs = lander_cspace(occupancy, mpp, cfg.lander.diameter_m)
        if layers is not None:
            lander_obs |= layers.lander_too_steep
        hazard_obs = rover_cspace(occupancy, mpp, cfg.rover.width_m, cfg.rover.margin_m,
                                  cfg.rover.footprint)
    with stage(t, "candidates", log):
        px = sample_band(tuple(site.pit.center_px), cfg.band.inner_m, cfg.band.outer_m, mpp,
                         cfg.band.candidates, seed)
        cands = classify(px, lander_obs, mpp, cfg.lander.diameter_m)
        if not cands.inside.any():
            raise InputError(f"the LZ band {cfg.band.inner_m:g}-{cfg.band.outer_m:g} m around "
                             f"the pit lies outside the image; use a larger image or a smaller "
                             f"band")
        if not cands.viable.any():
            slope = (f" or tilt more than lander.max_slope_deg = {cfg.lander.max_slope_deg:g} "
                     f"deg" if layers is not None else "")
            raise InputError(f"no viable landing zone: all {len(px)} candidates in the band "
                             f"are within {cfg.lander.diameter_m / 2:g} m of a hazard{slope} or "
                             f"off the image; widen the band or reduce lander.diameter_m")
    with stage(t, "costmap", log):
        cost_layers: list[Layer] = [ObstacleLayer(hazard_obs)]
        if layers is not None:
            cost_layers += terrain_cost_layers(layers, cfg.terrain)
        costmap = compose(cost_layers, hazard_obs.shape)
        blocked = ~np.isfinite(costmap)
    with stage(t, "goals", log):
        goals = goal_sites(site.pit.mask, blocked, hazard_obs, layers, cfg, mpp)
    notes.append(goals.note)
    min_view = cfg.goal.min_view if goals.vantages is not None else 0.0
    objective = make_objective(cfg.objective, cfg.requirement_m, cfg.length_margin_m, min_view)
    space = build_space(costmap, blocked, mpp, cands.viable_px, goals.cells_rc, objective)
    return PlanningSpace(site, lander_obs, blocked, cands, goals.cells_rc, costmap, objective,
                         space, t, layers, goals, tuple(notes))


def _as_made(cfg: MissionConfig, site: SiteMap) -> MissionConfig:
    """The config as the plan was made: the site's illumination and detection settings."""
    changes: dict = {"illumination": site.illumination}
    if site.hazards.params is not None:
        changes["hazards"] = dataclasses.replace(site.hazards.params, sun_elevation_deg=None,
                                                 sun_azimuth_deg=None)
    return cfg.replace(**changes)


def plan_on_map(site: SiteMap, config: MissionConfig | None = None, seed: int = 0, *,
                terrain: Terrain | None = None, progress: bool = False,
                log: Log | None = None) -> Plan:
    """Plan a landing zone, rover route and rim goal on a site map (``detect_site`` or
    ``site_from_masks``) with the optimiser ``config.optimizer``, on ``terrain`` (an orbital
    DTM, ``planner.terrain``; None: the hazard map alone). ``seed`` draws the LZ candidates
    and seeds the optimiser. Raises ``InputError`` when no plan can be made."""
    cfg = config or MissionConfig()
    ps = planning_space(site, cfg, seed, terrain=terrain, log=log)
    t = {**site.timings_s, **ps.timings_s}
    optimize = get_optimizer(cfg.optimizer)
    with stage(t, "optimize", log):
        result = optimize(ps.space, cfg, seed, progress)
    if result.best is None or not result.best.reachable:
        raise InputError("no reachable goal: no viable LZ has a collision-free route to the pit "
                         "rim; check the pit centre and the hazard map")
    return Plan(site.frame, _as_made(cfg, site), seed, ps.objective, result.best, result,
                site.pit, site.hazards, ps.candidates, ps.rim_goals_rc, ps.lander_obstacle,
                ps.rover_obstacle, ps.costmap, t, site.source,
                site.illumination.sun_elevation_deg, site, ps.space, ps.terrain, ps.goals,
                list(ps.notes))


def _image_sun(site: SiteMap) -> Illumination | None:
    """The image's sun: the elevation given, the azimuth given or estimated by hazard
    detection; None when either is unknown."""
    e = site.illumination.sun_elevation_deg
    a = site.illumination.sun_azimuth_deg
    if a is None:
        a = site.hazards.sun_azimuth_deg
    return None if e is None or a is None else Illumination(e, a)


# ``refine_with_shading``'s signature: a caller may pass a memo of it (the built-in scene's
# cache, ``sim.scene.cache``) so that a DTM refined once for an image is read back.
RefineFn = Callable[[Terrain, np.ndarray, Illumination, float, tuple[int, int, int, int]],
                    Terrain]


# Beyond the LZ band's outer edge (and the lander's disc) a route strays this far at most.
WINDOW_MARGIN_M = 60.0


def planning_window(pit_center_px: tuple[float, float], frame: GridFrame,
                    config: MissionConfig) -> tuple[int, int, int, int]:
    """``(r0, r1, c0, c1)``: the square around the pit (``(col, row)``) that the LZs and their
    routes lie in: the band's outer radius, the lander's disc and ``WINDOW_MARGIN_M``."""
    f = frame
    reach = (config.band.outer_m + config.lander.diameter_m / 2.0 + WINDOW_MARGIN_M) / f.mpp
    c, r = pit_center_px
    return (max(int(r - reach), 0), min(int(r + reach) + 1, f.rows),
            max(int(c - reach), 0), min(int(c + reach) + 1, f.cols))


def image_terrain(image: np.ndarray, site: SiteMap, terrain: Terrain | None,
                  config: MissionConfig, log: Log | None = None,
                  refine: RefineFn | None = None) -> Terrain | None:
    """The terrain ``plan_mission`` plans on: a given DTM refined by photoclinometry from the
    image (``terrain.refine_m`` > 0 and the sun known; by ``refine``, default
    ``refine_with_shading``), the DTM as is, or without one photoclinometry alone (the sun
    known); None when there is nothing to plan on."""
    sun = _image_sun(site)
    if sun is None or (terrain is not None and config.terrain.refine_m <= 0):
        return terrain
    t: dict[str, float] = {}
    with stage(t, "photoclinometry", log):
        if terrain is None:
            terrain = terrain_from_image(image, site.frame, sun)
        elif terrain.kind == "dem":
            terrain = (refine or refine_with_shading)(
                terrain, image, sun, config.terrain.refine_m,
                planning_window(site.pit.center_px, site.frame, config))
    site.timings_s.update(t)
    return terrain


def plan_mission(image: np.ndarray, mpp: float, mission: MissionConfig | None = None, *,
                 pit_center_px: tuple[float, float] | None = None, seed: int = 0,
                 progress: bool = False, log: Log | None = None,
                 source: str = "array", sun_elevation_deg: float | None = None,
                 terrain: Terrain | None = None, refine: RefineFn | None = None) -> Plan:
    """Plan a landing zone, rover route and rim goal from an orbital image:
    ``plan_on_map(detect_site(image, mpp, mission.illumination, mission.hazards), mission,
    terrain=terrain)``. ``terrain`` is a co-registered orbital DTM on the image grid
    (``planner.terrain.load_terrain`` for ``--dem FILE``). With ``terrain.source = "auto"`` and
    the image's sun known, a DTM is refined by photoclinometry from the image below
    ``terrain.refine_m`` (by ``refine``: ``refine_with_shading`` or a caller's memo of it),
    and without a DTM the plan is made on photoclinometry alone; the plan's notes say which.

    ``image`` is 2-D uint8/uint16 (row 0 north), ``mpp`` metres per pixel, ``pit_center_px`` an
    optional ``(col, row)`` hint. ``sun_elevation_deg``, when given, overrides the
    configuration's sun elevation (orbital images carry it in their metadata, e.g. LROC's
    incidence angle): with it, hazard detection keeps only features whose shading implies a
    steep wall, which removes the degraded (traversable) craters that dominate false alarms.
    Raises ``InputError`` when no plan can be made, saying why.
    """
    cfg = mission or MissionConfig()
    illumination = cfg.illumination
    if sun_elevation_deg is not None:
        illumination = Illumination(sun_elevation_deg, illumination.sun_azimuth_deg)
    site = detect_site(image, mpp, illumination, cfg.hazards, pit=cfg.pit,
                       allow_unresolved=cfg.allow_unresolved, pit_center_px=pit_center_px,
                       log=log, source=source)
    if cfg.terrain.source == "auto":
        terrain = image_terrain(image, site, terrain, cfg, log, refine)
    return plan_on_map(site, cfg, seed, terrain=terrain, progress=progress, log=log)
