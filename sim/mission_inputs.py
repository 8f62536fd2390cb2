"""What a simulated mission needs (``MissionInputs``), from a ``planner.plan.Plan`` (made in
this process or read back by ``planner.plan_io.load_plan``) and the world it is driven on: the
truth scene it was planned on, or for a real image a DEM or photoclinometric terrain."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.onboard.replanner import polyline_length_m
from sim.arena import Rocks

SCENE_TERRAIN = "scene truth elevation"


@dataclass
class MissionInputs:
    """What a simulated mission needs, whatever made the plan.

    ``frame``: the plan's pixel grid (= the scene's). ``elevation_m``: truth bare elevation on
    it (m). ``rocks``: every truth rock. ``rover_obstacle``: the planner's rover C-space (True =
    blocked) on ``frame``. ``waypoints_m``: the route (K, 2) site metres, LZ first, goal last.
    ``rim_goals_m``: (G, 2) site metres, every goal site the planner found (a ring back from
    the pit edge); reaching any of them is reaching the goal, and the rover retargets to the
    nearest reachable one when its goal is cut off (default: just the planned goal).
    """

    frame: GridFrame
    elevation_m: np.ndarray
    rocks: Rocks
    rover_obstacle: np.ndarray
    waypoints_m: np.ndarray
    requirement_m: float
    margin_m: float
    planned_length_m: float | None = None
    terrain_source: str = SCENE_TERRAIN
    rim_goals_m: np.ndarray | None = None
    rated_slope_deg: float = 20.0  # the rover's rated slope (the plan's rover.max_slope_deg)
    # The planner's costmap (cost per metre, inf = blocked) with its terrain layers: the
    # rover's global map starts from it, so a replan keeps the slopes the plan avoided.
    prior_cost: np.ndarray | None = None

    def __post_init__(self) -> None:
        shape = tuple(self.frame.shape)
        grids = [("elevation_m", self.elevation_m), ("rover_obstacle", self.rover_obstacle)]
        if self.prior_cost is not None:
            grids.append(("prior_cost", self.prior_cost))
        for name, a in grids:
            if np.shape(a) != shape:
                raise InputError(f"{name}: expected the plan grid {shape}, got {np.shape(a)} "
                                 f"(was the plan made on this scene's image?)")
        wp = np.asarray(self.waypoints_m, dtype=np.float64)
        if wp.ndim != 2 or wp.shape[1] != 2 or len(wp) < 2:
            raise InputError(f"waypoints: expected (K >= 2, 2) site metres, got {wp.shape}")
        self.waypoints_m = wp
        rim = wp[-1:] if self.rim_goals_m is None else np.asarray(self.rim_goals_m, np.float64)
        if rim.ndim != 2 or rim.shape[1] != 2 or not np.all(np.isfinite(rim)):
            raise InputError(f"rim goals: expected (G, 2) finite site metres, got {rim.shape}")
        self.rim_goals_m = rim if len(rim) else wp[-1:]
        if self.planned_length_m is None:
            self.planned_length_m = polyline_length_m(wp)


def scene_rocks(scene: Any) -> Rocks:
    """A ``Rocks`` table of every rock of a ``sim.scene.Scene``."""
    r = scene.rocks
    return Rocks(r["x_m"], r["y_m"], r["diameter_m"], r["height_m"])


def inputs_from_plan(plan: Any, scene: Any) -> MissionInputs:
    """Inputs from an in-memory ``planner.mission.Plan`` and the scene it was planned on."""
    _check_same_grid(plan.frame, scene.frame)
    return MissionInputs(frame=plan.frame, elevation_m=scene.elevation_m,
                         rocks=scene_rocks(scene), rover_obstacle=plan.rover_obstacle,
                         waypoints_m=plan.waypoints_m, requirement_m=plan.config.requirement_m,
                         margin_m=plan.config.rover.margin_m,
                         planned_length_m=float(plan.length_m),
                         rim_goals_m=_rim_goals_of_plan(plan),
                         rated_slope_deg=float(plan.config.rover.max_slope_deg),
                         prior_cost=_prior_cost(plan))


def _prior_cost(plan: Any) -> np.ndarray | None:
    """The plan's costmap when it was planned on terrain (else the C-space says it all)."""
    if getattr(plan, "terrain", None) is None or getattr(plan, "costmap", None) is None:
        return None
    return np.asarray(plan.costmap, dtype=np.float32)


def _rim_goals_of_plan(plan: Any) -> np.ndarray | None:
    rc = np.asarray(getattr(plan, "rim_goals_rc", np.zeros((0, 2))), dtype=np.float64)
    return plan.frame.px_to_m(rc[:, ::-1]) if rc.ndim == 2 and len(rc) else None


def inputs_from_terrain(plan: Any, elevation_m: np.ndarray, terrain_source: str
                        ) -> MissionInputs:
    """Inputs for a plan made on a real image: no truth scene, so the terrain is a DEM or the
    photoclinometric surface, and the only rocks are the hidden ones placed on the route."""
    empty = Rocks(np.empty(0), np.empty(0), np.empty(0), np.empty(0))
    return MissionInputs(frame=plan.frame, elevation_m=np.asarray(elevation_m, np.float32),
                         rocks=empty, rover_obstacle=plan.rover_obstacle,
                         waypoints_m=plan.waypoints_m, requirement_m=plan.config.requirement_m,
                         margin_m=plan.config.rover.margin_m,
                         planned_length_m=float(plan.length_m), terrain_source=terrain_source,
                         rim_goals_m=_rim_goals_of_plan(plan),
                         rated_slope_deg=float(plan.config.rover.max_slope_deg),
                         prior_cost=_prior_cost(plan))


def _check_same_grid(a: GridFrame, b: GridFrame) -> None:
    if tuple(a.shape) != tuple(b.shape) or not math.isclose(a.mpp, b.mpp):
        raise InputError(f"plan grid {tuple(a.shape)} at {a.mpp} m/px does not match the scene "
                         f"grid {tuple(b.shape)} at {b.mpp} m/px; give the scene the plan was "
                         f"made on")
