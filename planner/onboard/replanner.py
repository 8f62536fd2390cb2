"""The rover's replanner: D* Lite (``planner.search.dstar_lite``) on its map, and the watch on
the route being followed.

Newly blocked cells go to D* Lite's ``update_cells`` as the map finds them (``cells_blocked``);
a replan moves the start to the rover's cell and repairs the search. The cell path is then
simplified to waypoints by line of sight on the obstacle mask and the dearer band around
hazards (``planner.waypoints.
simplify``), so replanned routes are drawn like planned ones.

A replan is needed when a cell blocked *after* the current route was set lies on the route
ahead (``route_conflict``); cells blocked before were already avoided by it.

The start: the rover's cell, or the nearest free cell within ``escape_m`` when a detection
blocked the cell it stands on (an obstacle seen within the inflation radius). The goal: a
cell; when a rock is found on it, the nearest free cell within ``goal_slack_m`` (inside the
mission's goal tolerance) replaces it. D* Lite's goal is fixed, so a new goal (moved, or a
retarget: ``set_goal``) is a fresh search.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from planner.core.errors import InputError
from planner.onboard.rover_map import RoverMap
from planner.search.dstar_lite import DStarLite
from planner.waypoints import simplify as simplify_path

# Route samples per cell for the conflict watch: a quarter cell, so no cell the route crosses
# is stepped over.
ROUTE_WATCH_STEP_CELLS = 0.25
# The watch starts this far (m of arc) behind the rover's projection on the route: the
# projection can run a little ahead of the chassis, and a cell blocked under it still counts.
CONFLICT_BEHIND_M = 0.5


def simplify(path_rc: np.ndarray, obstacle: np.ndarray, mpp: float) -> np.ndarray:
    """Waypoints ``(m, 2)`` float (row, col) of a cell path: the planner's own line-of-sight
    simplifier (``planner.waypoints.simplify``)."""
    out = simplify_path(np.asarray(path_rc, dtype=np.int64), obstacle, mpp)
    return np.asarray(out.polyline, dtype=np.float64)


def polyline_length_m(xy_m: np.ndarray) -> float:
    """Length (m) of a ``(K, 2)`` polyline (0 for fewer than two points)."""
    p = np.asarray(xy_m, dtype=np.float64)
    return float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0


@dataclass(frozen=True)
class ReplanResult:
    """One replan: ``ok`` False when no route exists; ``path_rc`` the D* cell path,
    ``polyline_xy_m`` the simplified waypoints (site m), ``cost_m`` the D* cost (m),
    ``expanded`` D* expansions, ``start_rc`` the start cell used (the nearest free cell when
    the rover's own cell is blocked: ``escaped``)."""

    ok: bool
    path_rc: np.ndarray | None
    polyline_xy_m: np.ndarray | None
    cost_m: float
    expanded: int
    start_rc: tuple[int, int]
    escaped: bool


class Replanner:
    """D* Lite from the rover to ``goal_xy_m`` (site m) on ``rover_map`` (see module doc)."""

    def __init__(self, rover_map: RoverMap, goal_xy_m: np.ndarray, escape_m: float = 3.0,
                 goal_slack_m: float = 3.0) -> None:
        if not (escape_m >= 0 and goal_slack_m >= 0):
            raise InputError(f"replanner: expected escape_m >= 0 and goal_slack_m >= 0 m, got "
                             f"{escape_m}, {goal_slack_m}")
        self.map = rover_map
        frame = rover_map.frame
        goal = frame.xy_to_rc(np.asarray(goal_xy_m, dtype=np.float64))
        if not frame.inside_rc(goal):
            raise InputError(f"goal {tuple(np.round(goal_xy_m, 2))} m lies outside the rover map")
        self.goal_rc = (int(goal[0]), int(goal[1]))
        self.goal_xy_m = np.asarray(goal_xy_m, dtype=np.float64)
        self.escape_m = float(escape_m)
        self.goal_slack_m = float(goal_slack_m)
        self.goal_moves = 0
        self._dstar: DStarLite | None = None
        self._route_epoch = 0
        self._route_rc = np.zeros((0, 2), dtype=np.int64)
        self._route_s = np.zeros(0)

    @property
    def goal_point_m(self) -> np.ndarray:
        """The goal being planned to (site m): the given goal, or the free cell that replaced
        it after a rock was found on it."""
        return self.goal_xy_m if self.goal_moves == 0 else self.map.frame.rc_to_xy(
            np.array(self.goal_rc))

    def set_goal(self, rc: tuple[int, int]) -> bool:
        """Plan to cell ``rc`` from now on (its centre is the goal point); True if it changed."""
        new = (int(rc[0]), int(rc[1]))
        if new == self.goal_rc:
            return False
        self.goal_rc = new
        self.goal_xy_m = self.map.frame.rc_to_xy(np.array(new, dtype=np.float64))
        self.goal_moves = 0  # goal_point_m is the new cell itself
        self._dstar = None
        return True

    def cells_changed(self, cells_rc: np.ndarray) -> None:
        """Tell the search about cells whose cost the map just changed (blocked, dearer or,
        after ``RoverMap.clear_vetoes``, free again)."""
        if self._dstar is not None and len(cells_rc):
            self._dstar.update_cells(cells_rc, self.map.cost_at(np.asarray(cells_rc)))

    def start_cell(self, xy_m: np.ndarray) -> tuple[tuple[int, int], bool]:
        """The rover's cell, or the nearest free cell within ``escape_m`` when it is blocked."""
        return self.map.nearest_free(xy_m, self.escape_m)

    def replan(self, xy_m: tuple[float, float]) -> ReplanResult:
        """Plan from the rover's position to the goal on the current map (D* Lite repair)."""
        m = self.map
        start, escaped = self.start_cell(np.asarray(xy_m, dtype=np.float64))
        if m.blocked[self.goal_rc]:
            goal, moved = m.nearest_free(self.goal_xy_m, self.goal_slack_m)
            if moved:
                self.goal_rc = goal
                self.goal_moves += 1
                self._dstar = None
        if self._dstar is None:
            self._dstar = DStarLite(m.costmap(), m.mpp, start, self.goal_rc)
        else:
            self._dstar.move_start(start)
        res = self._dstar.plan()
        if res.path is None:
            return ReplanResult(False, None, None, math.inf, res.expanded, start, escaped)
        # Line of sight over the blocked cells and the dearer band around hazards: a shortcut
        # must not cut through the band the search paid to keep out of.
        poly_rc = simplify(res.path, m.blocked | (m.hazard_layer.extra > 0), m.mpp)
        return ReplanResult(True, res.path, m.frame.rc_to_xy(poly_rc), float(res.cost_m),
                            int(res.expanded), start, escaped)

    # ---- the route being followed ----------------------------------------------------------
    def set_route(self, polyline_xy_m: np.ndarray) -> None:
        """Remember the route now being followed: cells sampled every quarter cell along it,
        with their arc length; cells blocked from now on count as conflicts."""
        frame = self.map.frame
        p = np.asarray(polyline_xy_m, dtype=np.float64)
        cells, arcs = [], []
        s0 = 0.0
        for a, b in itertools.pairwise(p):
            seg = float(np.hypot(*(b - a)))
            n = max(math.ceil(seg / (ROUTE_WATCH_STEP_CELLS * self.map.mpp)), 1)
            t = np.linspace(0.0, 1.0, n + 1)
            xy = a + t[:, None] * (b - a)
            cells.append(frame.xy_to_rc(xy))
            arcs.append(s0 + t * seg)
            s0 += seg
        if cells:
            rc = np.concatenate(cells)
            s = np.concatenate(arcs)
            ok = frame.inside_rc(rc)
            self._route_rc, self._route_s = rc[ok], s[ok]
        else:
            self._route_rc, self._route_s = np.zeros((0, 2), np.int64), np.zeros(0)
        self._route_epoch = self.map.epoch

    def route_conflict(self, progress_m: float,
                       behind_m: float = CONFLICT_BEHIND_M) -> np.ndarray:
        """Route cells from ``progress_m - behind_m`` (m of arc) on that were blocked after the
        route was set, ``(k, 2)`` in route order (empty: the route ahead is still clear)."""
        if self.map.epoch == self._route_epoch or len(self._route_rc) == 0:
            return np.zeros((0, 2), dtype=np.int64)
        ahead = self._route_s >= progress_m - behind_m
        rc = self._route_rc[ahead]
        hit = self.map.stamp[rc[:, 0], rc[:, 1]] > self._route_epoch
        return rc[hit]
