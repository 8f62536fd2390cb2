"""The facade, open at every stage: the paper's pipeline end to end, and each half alone.

``detect_site(image, mpp, illumination, params) -> SiteMap`` (``planner.site``) runs the
orbital stages (hazards, pit); ``site_from_masks`` makes a site from a caller's own maps.
``plan_on_map(site, config, seed) -> Plan`` plans on any site: configuration spaces -> LZ
candidates -> goals (KNN) -> costmap -> the optimiser named in the config (looked up in
``planner.optimize.registry``) -> waypoints. ``planning_space`` stops before the optimiser
and gives the solution space a study can run its own optimisers on.
``plan_mission(image, mpp, mission)`` is ``plan_on_map(detect_site(...))``.
Each stage is its own module, plain data in and out.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from planner.candidates import Candidates, classify, sample_band
from planner.config import MissionConfig
from planner.core.errors import InputError
from planner.core.illumination import Illumination
from planner.costmap import ObstacleLayer, compose
from planner.cspace import clearance_m, lander_cspace, rover_cspace
from planner.objective import Objective, make_objective
from planner.optimize.registry import get_optimizer
from planner.optimize.space import SolutionSpace, build_space
from planner.plan import Plan
from planner.plan_io import PLAN_SCHEMA_VERSION
from planner.site import Log, SiteMap, detect_site, site_from_masks, stage

__all__ = ["PLAN_SCHEMA_VERSION", "Plan", "PlanningSpace", "SiteMap", "detect_site",
           "plan_mission", "plan_on_map", "planning_space", "rim_goal_cells", "site_from_masks"]


def rim_goal_cells(pit_mask: np.ndarray, rover_obstacle: np.ndarray, mpp: float,
                   standoff_m: float) -> np.ndarray:
    """Goal sites: a one-cell ring ``standoff_m`` back from the pit edge, free for the rover.

    The paper's goals are the rim pixels themselves; with the rover's footprint (and margin) the
    cells at the edge are in collision, and a real rover stops short of a near-vertical wall.
    """
    d = clearance_m(pit_mask, mpp)
    ring = (d > standoff_m) & (d <= standoff_m + mpp) & ~rover_obstacle
    return np.argwhere(ring).astype(np.int64)


@dataclass(frozen=True)
class PlanningSpace:
    """Everything ``plan_on_map`` makes from a site before its optimiser runs."""

    site: SiteMap
    lander_obstacle: np.ndarray  # bool lander C-space (True = an LZ centre there is unsafe)
    rover_obstacle: np.ndarray  # bool rover C-space
    candidates: Candidates
    rim_goals_rc: np.ndarray  # (G, 2) int64 goal sites
    costmap: np.ndarray
    objective: Objective
    space: SolutionSpace
    timings_s: dict[str, float]


def planning_space(site: SiteMap, config: MissionConfig | None = None, seed: int = 0, *,
                   log: Log | None = None) -> PlanningSpace:
    """C-spaces, LZ candidates (drawn with ``seed``), rim goals, costmap and the solution space
    of ``site``. Raises ``InputError`` when the band misses the image, no LZ is viable or the
    rim is blocked, saying why."""
    cfg = config or MissionConfig()
    mpp = site.frame.mpp
    occupancy = site.occupancy
    t: dict[str, float] = {}
    with stage(t, "cspace", log):
        lander_obs = lander_cspace(occupancy, mpp, cfg.lander.diameter_m)
        rover_obs = rover_cspace(occupancy, mpp, cfg.rover.width_m, cfg.rover.margin_m,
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
            raise InputError(f"no viable landing zone: all {len(px)} candidates in the band "
                             f"are within {cfg.lander.diameter_m / 2:g} m of a hazard or off the "
                             f"image; widen the band or reduce lander.diameter_m")
    objective = make_objective(cfg.objective, cfg.requirement_m, cfg.length_margin_m)
    with stage(t, "goals", log):
        rim = rim_goal_cells(site.pit.mask, rover_obs, mpp, cfg.rover.goal_standoff_m)
        if len(rim) == 0:
            raise InputError("no rim goal: the whole pit rim is blocked for the rover; reduce "
                             "rover.goal_standoff_m or rover.margin_m")
    with stage(t, "costmap", log):
        costmap = compose([ObstacleLayer(rover_obs)], rover_obs.shape)
    space = build_space(costmap, rover_obs, mpp, cands.viable_px, rim, objective)
    return PlanningSpace(site, lander_obs, rover_obs, cands, rim, costmap, objective, space, t)


def _as_made(cfg: MissionConfig, site: SiteMap) -> MissionConfig:
    """The config as the plan was made: the site's illumination and detection settings."""
    changes: dict = {"illumination": site.illumination}
    if site.hazards.params is not None:
        changes["hazards"] = dataclasses.replace(site.hazards.params, sun_elevation_deg=None,
                                                 sun_azimuth_deg=None)
    return cfg.replace(**changes)


def plan_on_map(site: SiteMap, config: MissionConfig | None = None, seed: int = 0, *,
                progress: bool = False, log: Log | None = None) -> Plan:
    """Plan a landing zone, rover route and rim goal on a site map (``detect_site`` or
    ``site_from_masks``) with the optimiser ``config.optimizer``. ``seed`` draws the LZ
    candidates and seeds the optimiser. Raises ``InputError`` when no plan can be made."""
    cfg = config or MissionConfig()
    ps = planning_space(site, cfg, seed, log=log)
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
                site.illumination.sun_elevation_deg, site, ps.space)


def plan_mission(image: np.ndarray, mpp: float, mission: MissionConfig | None = None, *,
                 pit_center_px: tuple[float, float] | None = None, seed: int = 0,
                 progress: bool = False, log: Log | None = None,
                 source: str = "array", sun_elevation_deg: float | None = None) -> Plan:
    """Plan a landing zone, rover route and rim goal from an orbital image:
    ``plan_on_map(detect_site(image, mpp, mission.illumination, mission.hazards), mission)``.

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
    return plan_on_map(site, cfg, seed, progress=progress, log=log)
