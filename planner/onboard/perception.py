"""The rover's onboard navigation state: its two maps, its planners and its goal sites.

- ``planner.onboard.local_map.LocalMap``: the fine rolling grid around the rover, filled
  from every sensed point, with step, slope and roughness per cell over its footprint;
- ``planner.onboard.local_planner.LocalPlanner``: every motion checked with the footprint on
  that map (a fan of arcs when the follower's is not clear);
- ``planner.onboard.rover_map.RoverMap``: the global costmap beyond (prior C-space from orbit,
  keep-near bias, and the local map's hazards fused into it);
- ``planner.onboard.replanner.Replanner``: D* Lite on the global map, and the watch on the
  route being followed (a cell blocked on the route ahead calls for a replan);
- ``planner.onboard.goal_sites.GoalSites``: the rim goal sites; any of them is the goal, and
  when the goal is cut off the rover retargets to the one nearest by path cost.

``Perception`` wires them: a scan's points go into the local map, its new hazard cells into
the global map, the cells that changed to D* Lite, and a retarget hands the chosen site to the
replanner as its new goal.
"""

from __future__ import annotations

import numpy as np

from planner.core.frames import GridFrame
from planner.onboard.footprint import Footprint
from planner.onboard.goal_sites import GoalSites
from planner.onboard.local_map import LocalMap, LocalMapConfig
from planner.onboard.local_planner import LocalPlanner, LocalPlannerConfig
from planner.onboard.replanner import (
    CONFLICT_BEHIND_M,
    Replanner,
    ReplanResult,
    polyline_length_m,
    simplify,
)
from planner.onboard.rover_map import RoverMap, disc_stencil, segment_samples

__all__ = ["Perception", "ReplanResult", "disc_stencil", "polyline_length_m", "simplify"]


class Perception:
    """The rover's maps, planners and goal sites; the global ones on ``grid`` (a crop of the
    plan's grid).

    ``prior_obstacle``: bool ``(rows, cols)`` on ``grid`` (True = blocked in the plan's rover
    C-space). ``goal_xy_m``: the goal (site m). ``inflate_m``: the radius around a hazard
    point the rover's centre may not enter on the global map, ``soft_m`` / ``soft_cost`` the
    dearer band beyond it. ``escape_m``: how far the start may move off a blocked rover cell;
    ``goal_slack_m``: how far the goal may move off a hazard found on it. ``keep_near_xy_m``:
    the planned route, with ``keep_near_cost`` the bias per metre at ``keep_near_cap_m`` from
    it and beyond. ``goal_sites_xy_m``: ``(K, 2)`` every acceptable goal site (site m; the
    pit's rim goals), targets for ``retarget``; sites off the map are dropped (default: just
    the goal). ``footprint``: the rover's (default: 1 m x 0.96 m, as ``models/rover.xml``),
    for the local planner; ``start_xy_m``: where the local map starts; ``steep_cost``: the
    extra cost per metre of a global cell on ground the local map found too steep.
    """

    def __init__(self, prior_obstacle: np.ndarray, grid: GridFrame, goal_xy_m: np.ndarray,
                 inflate_m: float, escape_m: float = 3.0, goal_slack_m: float = 3.0,
                 keep_near_xy_m: np.ndarray | None = None, keep_near_cost: float = 0.1,
                 keep_near_cap_m: float = 10.0,
                 goal_sites_xy_m: np.ndarray | None = None, soft_m: float | None = None,
                 soft_cost: float = 2.0, footprint: Footprint | None = None,
                 local_map: LocalMapConfig | None = None,
                 local_planner: LocalPlannerConfig | None = None,
                 start_xy_m: tuple[float, float] | None = None,
                 steep_cost: float = 5.0, prior_cost: np.ndarray | None = None) -> None:
        self.grid = grid
        self.mpp = float(grid.mpp)
        self.map = RoverMap(prior_obstacle, grid, inflate_m, keep_near_xy_m, keep_near_cost,
                            keep_near_cap_m, soft_m, soft_cost, prior_cost=prior_cost)
        self.planner = Replanner(self.map, goal_xy_m, escape_m, goal_slack_m)
        self.goals = GoalSites(grid, self.planner.goal_rc, goal_sites_xy_m)
        self.goal_retargets = 0
        start = start_xy_m if start_xy_m is not None else (
            tuple(keep_near_xy_m[0]) if keep_near_xy_m is not None else grid.center_xy_m)
        self.local = LocalMap(local_map, (float(start[0]), float(start[1])))
        self.footprint = footprint or Footprint(0.5, 0.48)
        self.motion = LocalPlanner(self.local, self.footprint, local_planner)
        self.steep_cost = float(steep_cost)
        self._stood: tuple[float, float] | None = None  # where ``stand`` was last called

    # ---- views -----------------------------------------------------------------------------
    @property
    def blocked(self) -> np.ndarray:
        return self.map.blocked

    @property
    def detected(self) -> np.ndarray:
        return self.map.detected

    @property
    def escape_m(self) -> float:
        return self.planner.escape_m

    @property
    def goal_rc(self) -> tuple[int, int]:
        return self.planner.goal_rc

    @property
    def goal_xy_m(self) -> np.ndarray:
        return self.planner.goal_xy_m

    @property
    def goal_point_m(self) -> np.ndarray:
        return self.planner.goal_point_m

    @property
    def goal_moves(self) -> int:
        return self.planner.goal_moves

    @property
    def goal_sites_rc(self) -> np.ndarray:
        return self.goals.sites_rc

    @property
    def cells_blocked_by_detection(self) -> int:
        return self.map.cells_blocked_by_detection

    @property
    def points_ingested(self) -> int:
        return self.map.points_ingested

    def costmap(self) -> np.ndarray:
        """float32 cost per metre: >= 1 free, inf blocked (a new array)."""
        return self.map.costmap()

    # ---- sensing ---------------------------------------------------------------------------
    def ingest(self, points_m: np.ndarray) -> np.ndarray:
        """Fuse hazard points ``(K, >=2)`` (site m) into the global map. Returns the ``(k, 2)``
        cells whose cost changed (already sent to D* Lite)."""
        cells = self.map.ingest(points_m)
        self.planner.cells_changed(cells)
        return cells

    def sense(self, points_m: np.ndarray, xy_m: tuple[float, float]) -> np.ndarray:
        """A scan from near ``xy_m``: every sensed point ``(K, 3)`` (site m; NaN rows for rays
        that returned none) into the local map; its new obstacle cells into the global map as
        hazards, and the global cells whose centre lies on too-steep ground made dearer by
        ``steep_cost``. Returns the global cells whose cost changed."""
        lm = self.local
        lm.recentre(xy_m)
        lm.add_points(points_m)
        cells = self.ingest(lm.new_obstacles())
        # Global cells under the local window whose centre the local map calls too steep.
        x0, x1, y0, y1 = lm.frame.bounds_m
        a = self.grid.xy_to_rc(np.array([[x0, y1], [x1, y0]]))
        r0, r1 = max(int(a[0, 0]), 0), min(int(a[1, 0]) + 1, self.grid.rows)
        c0, c1 = max(int(a[0, 1]), 0), min(int(a[1, 1]) + 1, self.grid.cols)
        if r0 >= r1 or c0 >= c1:
            return cells
        rr, cc = np.mgrid[r0:r1, c0:c1]
        rc = np.stack([rr.ravel(), cc.ravel()], axis=1)
        steep = rc[lm.too_steep_at(self.grid.rc_to_xy(rc))]
        dear = self.map.add_cost(steep, self.steep_cost)
        self.planner.cells_changed(dear)
        return np.concatenate([cells, dear]) if len(dear) else cells

    def stand(self, x_m: float, y_m: float, yaw_rad: float) -> None:
        """The rover stands here: the ground under its footprint is known, and the global
        cells its centre crossed since the last call are ones it drove (``mark_driven``)."""
        fp = self.footprint
        self.local.recentre((x_m, y_m))
        self.local.mark_traversed(x_m, y_m, yaw_rad, fp.half_length_m, fp.half_width_m)
        a = self._stood if self._stood is not None else (x_m, y_m)
        xy = segment_samples(np.array(a), np.array((x_m, y_m)), self.mpp)
        self.planner.cells_changed(self.map.mark_driven(self.grid.xy_to_rc(xy)))
        self._stood = (x_m, y_m)

    def near_detection(self, xy_m: tuple[float, float], radius_m: float) -> bool:
        return self.map.near_detection(xy_m, radius_m)

    def goal_site_within(self, xy_m: tuple[float, float], tol_m: float) -> np.ndarray | None:
        """The goal site nearest ``xy_m`` if within ``tol_m`` (site m), else None."""
        return self.goals.within(xy_m, tol_m)

    # ---- planning --------------------------------------------------------------------------
    def set_route(self, polyline_xy_m: np.ndarray) -> None:
        self.planner.set_route(polyline_xy_m)

    def route_conflict(self, progress_m: float,
                       behind_m: float = CONFLICT_BEHIND_M) -> np.ndarray:
        return self.planner.route_conflict(progress_m, behind_m)

    def replan(self, xy_m: tuple[float, float]) -> ReplanResult:
        return self.planner.replan(xy_m)

    def veto(self, xy_m: np.ndarray) -> np.ndarray:
        """Block the global cells under site points ``(k, 2)`` where the local planner found
        the footprint cannot go; returns the cells newly blocked (sent to D* Lite)."""
        cells = self.map.veto(self.grid.xy_to_rc(np.asarray(xy_m, dtype=np.float64)))
        self.planner.cells_changed(cells)
        return cells

    def penalise(self, xy_m: tuple[float, float], radius_m: float, cost: float) -> np.ndarray:
        """Make the global cells within ``radius_m`` of ``xy_m`` cost at least ``cost`` extra
        per metre (a pocket the rover could not get out of: ``recovery.pocket_cost``); returns
        the cells whose cost rose (sent to D* Lite)."""
        rc0 = self.grid.xy_to_rc(np.asarray(xy_m, dtype=np.float64))
        cells = np.asarray(rc0, dtype=np.int64)[None, :] + disc_stencil(radius_m, self.mpp)
        dear = self.map.add_cost(cells, cost)
        self.planner.cells_changed(dear)
        return dear

    def clear_vetoes(self) -> int:
        """Lift the local planner's vetoes (a recovery looks again); returns how many."""
        cells = self.map.clear_vetoes()
        self.planner.cells_changed(cells)
        return len(cells)

    def retarget(self, xy_m: tuple[float, float]) -> tuple[int, int] | None:
        """Make the goal site nearest by path cost from the rover (on the current map) the
        goal, and return its cell; None when no site is reachable (the goal is left as it
        was). Called when the goal is cut off: the next ``replan`` plans to the new goal."""
        start, _ = self.planner.start_cell(np.asarray(xy_m, dtype=np.float64))
        if self.map.blocked[start]:
            return None
        new = self.goals.nearest_by_cost(self.map.costmap(), self.mpp, start)
        if new is None:
            return None
        if self.planner.set_goal(new):
            self.goal_retargets += 1
        return new

    def drive_on(self, xy_m: tuple[float, float], min_dist_m: float) -> tuple[int, int] | None:
        """On the rim short of the traverse requirement by ``min_dist_m``: make the goal site
        cheapest to reach among those at least that far in a straight line (the route there
        makes the requirement up) the goal, and return its cell; None when none is reachable
        (the goal is left as it was)."""
        start, _ = self.planner.start_cell(np.asarray(xy_m, dtype=np.float64))
        if self.map.blocked[start]:
            return None
        new = self.goals.nearest_beyond(self.map.costmap(), self.mpp, start, min_dist_m)
        if new is None:
            return None
        if self.planner.set_goal(new):
            self.goal_retargets += 1
        return new
