"""Goal sites and retargeting: the goal is the pit rim, not one cell.

The planner finds many rim goal sites (a ring back from the pit edge); reaching any of them is
reaching the goal. The rover keeps those inside its map (cell centres, plus the planned goal)
and answers two questions:
- is the rover within the goal tolerance of a site (``near`` narrows it down in O(1) with a
  mask of the cells within reach of a site, for the 20 Hz stop rule; ``within`` is exact);
- when detections cut its goal off, which site is nearest by path cost on the current map
  (``nearest_by_cost``): one multi-source Dijkstra from the sites
  (``planner.search.field.distance_field``), read at the rover's cell.
"""

from __future__ import annotations

import cv2
import numpy as np

from planner.core.frames import GridFrame
from planner.search.field import distance_field

# Cells within tol + this many cells of a site may hold a point within tol of it: a point is
# at most half a cell diagonal (0.707 cells) from its cell centre.
NEAR_PAD_CELLS = 0.75


class GoalSites:
    """Goal sites on ``frame``: ``sites_xy_m`` ``(K, 2)`` site metres (sites off the map are
    dropped) plus the cell ``goal_rc`` of the planned goal (always a site: a plan's goal is
    one of its rim goals anyway). ``sites_rc`` sorted unique cells, ``xy_m`` their centres."""

    def __init__(self, frame: GridFrame, goal_rc: tuple[int, int],
                 sites_xy_m: np.ndarray | None = None) -> None:
        self.frame = frame
        rc = np.zeros((0, 2), np.int64)
        if sites_xy_m is not None:
            rc = frame.xy_to_rc(np.asarray(sites_xy_m, dtype=np.float64).reshape(-1, 2))
            rc = rc[frame.inside_rc(rc)]
        self.sites_rc = np.unique(np.vstack([rc, np.array([goal_rc])]), axis=0)
        self.xy_m = frame.rc_to_xy(self.sites_rc)
        self._near: tuple[float, np.ndarray] | None = None
        # Scalars of the frame for the per-step cell lookup (plain floats: no arrays made).
        self._cx, self._cy = frame.center_xy_m
        self._half_c, self._half_r = (frame.cols - 1) / 2.0, (frame.rows - 1) / 2.0

    def __len__(self) -> int:
        return len(self.sites_rc)

    def near(self, xy_m: tuple[float, float], tol_m: float) -> np.ndarray | None:
        """``xy_m`` (all site positions) when the rover's cell may lie within ``tol_m`` of a
        site, else None: a cheap prefilter for ``within`` and the goal stop rule."""
        if self._near is None or self._near[0] != tol_m:
            m = np.full(self.frame.shape, 255, np.uint8)
            m[self.sites_rc[:, 0], self.sites_rc[:, 1]] = 0
            d = cv2.distanceTransform(m, cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * self.frame.mpp
            self._near = (tol_m, d <= tol_m + NEAR_PAD_CELLS * self.frame.mpp)
        # GridFrame.xy_to_rc on two floats (same arithmetic; round() is half-to-even like rint).
        mpp = self.frame.mpp
        c = round((xy_m[0] - self._cx) / mpp + self._half_c)
        r = round(self._half_r - (xy_m[1] - self._cy) / mpp)
        if not (0 <= r < self.frame.rows and 0 <= c < self.frame.cols) \
                or not self._near[1][r, c]:
            return None
        return self.xy_m

    def within(self, xy_m: tuple[float, float], tol_m: float) -> np.ndarray | None:
        """The site (site m, its cell centre) nearest ``xy_m`` if within ``tol_m``, else None."""
        p = self.near(xy_m, tol_m)
        if p is None:
            return None
        d = np.hypot(p[:, 0] - xy_m[0], p[:, 1] - xy_m[1])
        k = int(np.argmin(d))
        return p[k] if d[k] <= tol_m else None

    def nearest_by_cost(self, costmap: np.ndarray, mpp: float,
                        start_rc: tuple[int, int]) -> tuple[int, int] | None:
        """The site cheapest to reach from ``start_rc`` on ``costmap``; None if none is."""
        # Symmetric move costs: the field from the sites is the cost to the nearest site.
        f = distance_field(costmap, mpp, self.sites_rc)
        k = int(f.source_index[start_rc])
        if k < 0 or not np.isfinite(f.dist_m[start_rc]):
            return None
        return int(self.sites_rc[k, 0]), int(self.sites_rc[k, 1])

    def nearest_beyond(self, costmap: np.ndarray, mpp: float, start_rc: tuple[int, int],
                       min_dist_m: float) -> tuple[int, int] | None:
        """The site cheapest to reach from ``start_rc`` among those at least ``min_dist_m``
        from it in a straight line (so any route there is at least that long); None if none
        is reachable. The rover on the rim short of its traverse requirement drives on to it."""
        x0, y0 = self.frame.rc_to_xy(np.array([start_rc]))[0]
        far = np.hypot(self.xy_m[:, 0] - x0, self.xy_m[:, 1] - y0) >= min_dist_m
        if not far.any():
            return None
        f = distance_field(costmap, mpp, np.array([start_rc]))
        d = np.where(far, f.dist_m[self.sites_rc[:, 0], self.sites_rc[:, 1]], np.inf)
        k = int(np.argmin(d))
        if not np.isfinite(d[k]):
            return None
        return int(self.sites_rc[k, 0]), int(self.sites_rc[k, 1])
