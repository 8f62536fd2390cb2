"""The planner's product: a landing zone, a route and a goal on the pit rim, with everything it
was made from (``Plan``). Written and read back by ``planner.plan_io``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.candidates import Candidates
from planner.config import MissionConfig
from planner.core.frames import GridFrame
from planner.objective import Objective
from planner.optimize.problem import Evaluation
from planner.optimize.result import OptimizerResult
from planner.orbital.hazards import HazardMap
from planner.orbital.pit import Pit

if TYPE_CHECKING:
    from planner.goals import GoalSites
    from planner.optimize.space import SolutionSpace
    from planner.site import SiteMap
    from planner.terrain import TerrainLayers

# Slope along the route is sampled every this many cells of the waypoint polyline.
PROFILE_STEP_CELLS = 0.5


@dataclass(frozen=True)
class RouteTerrain:
    """The terrain along the planned route (the waypoint polyline the rover drives), on the
    planner's elevation: ``arc_m`` (n,) distance along the route, ``slope_deg`` (n,) slope over
    the rover's footprint there, ``step_m`` (n,); the worst slope and where it is."""

    arc_m: np.ndarray
    slope_deg: np.ndarray
    step_m: np.ndarray

    @property
    def worst_slope_deg(self) -> float:
        return float(self.slope_deg.max()) if len(self.slope_deg) else 0.0

    @property
    def worst_at_m(self) -> float:
        return float(self.arc_m[int(np.argmax(self.slope_deg))]) if len(self.arc_m) else 0.0

    def distance_above_m(self, slope_deg: float) -> float:
        """Route length [m] on ground steeper than ``slope_deg``."""
        if len(self.arc_m) < 2:
            return 0.0
        ds = np.diff(self.arc_m)
        steep = self.slope_deg > slope_deg
        return float(np.sum(ds * (steep[1:] | steep[:-1])))


@dataclass
class Plan:
    """A landing zone, a route and a goal on the pit rim, with what it was made from.

    Cells are ``(row, col)`` ints internally; the JSON gives pixel ``(col, row)`` and site-frame
    metres (see ``planner.core.frames``). ``config`` is the configuration the plan was made
    with, its illumination and detection settings those the site map was made with.
    ``site`` and ``space`` are the site map and the optimisers' solution space it was planned
    on (a study can run other optimisers on the same space). ``terrain``: the terrain layers it
    was planned on (None: the hazard map alone); ``goals``: its goal sites (with the scored
    vantages in vantage mode); ``notes``: what it was planned on, in words.
    """

    frame: GridFrame
    config: MissionConfig
    seed: int
    objective: Objective
    best: Evaluation
    optimizer: OptimizerResult
    pit: Pit
    hazards: HazardMap
    candidates: Candidates
    rim_goals_rc: np.ndarray
    lander_obstacle: np.ndarray
    rover_obstacle: np.ndarray
    costmap: np.ndarray
    timings_s: dict[str, float] = field(default_factory=dict)
    source: str = "array"
    sun_elevation_deg: float | None = None
    site: SiteMap | None = None
    space: SolutionSpace | None = None
    terrain: TerrainLayers | None = None
    goals: GoalSites | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def lz_rc(self) -> tuple[int, int]:
        return self.best.start_rc

    @property
    def goal_rc(self) -> tuple[int, int]:
        return self.best.goal_rc

    @property
    def waypoints_m(self) -> np.ndarray:
        """Waypoint polyline in site-frame metres, LZ first."""
        return self.frame.px_to_m(self.best.polyline_rc[:, ::-1])

    @property
    def length_m(self) -> float:
        return self.best.polyline_length_m

    @property
    def route_terrain(self) -> RouteTerrain | None:
        """Slope and step along the waypoint polyline (None without terrain)."""
        if self.terrain is None or self.best.polyline_rc is None:
            return None
        from planner.terrain import slope_along

        arc, slope = slope_along(self.terrain.rover_slope_deg, self.best.polyline_rc,
                                 PROFILE_STEP_CELLS)
        _, step = slope_along(self.terrain.step_m, self.best.polyline_rc, PROFILE_STEP_CELLS)
        return RouteTerrain(arc * self.frame.mpp, slope, step)

    @property
    def goal_view(self) -> float | None:
        """The fraction of the pit the goal sees (None when not scored)."""
        v = self.goals.vantages if self.goals is not None else None
        return None if v is None else v.view_of(self.goal_rc)

    def summary(self) -> str:
        b = self.best
        lz_m = self.frame.px_to_m(np.array(b.start_rc[::-1], float))
        goal_m = self.frame.px_to_m(np.array(b.goal_rc[::-1], float))
        ok = "meets" if self.objective.meets_requirement(b.polyline_length_m) else "SHORT of"
        rt, view = self.route_terrain, self.goal_view
        terrain = ""
        if rt is not None:
            terrain = (f"; worst slope {rt.worst_slope_deg:.1f} deg at {rt.worst_at_m:.0f} m "
                       f"(limit {self.terrain.slope_limit_deg:g}, rated "
                       f"{self.terrain.rated_slope_deg:g})")
        if view is not None:
            terrain += f"; goal sees {view:.2f} of the pit"
        return (
            f"LZ ({lz_m[0]:.1f}, {lz_m[1]:.1f}) m -> goal ({goal_m[0]:.1f}, {goal_m[1]:.1f}) m; "
            f"drive {b.polyline_length_m:.1f} m along {len(b.polyline_rc)} waypoints "
            f"(grid path {b.grid_length_m:.1f} m), {ok} the {self.config.requirement_m:.0f} m "
            f"requirement; {self.objective.name} energy {b.energy:.2f} m; "
            f"{int(self.candidates.viable.sum())}/{len(self.candidates.viable)} LZ viable; "
            f"optimizer {self.optimizer.name} ({self.optimizer.evaluations} paths){terrain}")

    def to_dict(self, with_trace: bool = True) -> dict[str, Any]:
        """The plan.json document without its raster files (``planner.plan_io.save_plan``
        writes both; ``load_plan`` reads them back)."""
        from planner.plan_io import plan_document  # plan_io reads Plans back: import late

        return plan_document(self, with_trace=with_trace)
