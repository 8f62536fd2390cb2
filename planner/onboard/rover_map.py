"""The rover's map: a costmap composed of ``planner.costmap`` layers on a ``GridFrame``.

Layers (cost per metre, summed by ``planner.costmap.compose`` over the base cost 1):
- ``prior``: the planner's rover configuration space (``rover_map.png`` cropped to the
  mission region), an ``ObstacleLayer``: what the orbital image showed is impassable;
- ``keep_near``: an ``ArrayLayer`` of a small bias (at most ``keep_near_cost``) growing with
  the distance from the planned route (``route_bias``), so a replan rejoins the plan after an
  obstacle instead of taking another route of equal grid length;
- ``local hazards``: a ``HazardLayer``, what the local map (``planner.onboard.local_map``) found
  on the ground: obstacle and too-steep cells at 0.2 m, fused as points. A cell whose centre
  lies within ``inflate_m`` of a hazard point is impassable (the rover's centre may come no
  nearer at any heading: its half-width plus a margin), and a band out to ``soft_m`` costs
  extra, falling off linearly, so routes keep clear where they can. The real footprint, at
  its heading, is the local planner's to check (``planner.onboard.local_planner``); where it
  finds it cannot pass, it vetoes cells (``veto``).

Only cells near new hazard points are touched (a stencil around each). Each newly blocked
cell is stamped with an epoch, so a route can ask which of its cells were blocked after it was
made (``planner.onboard.replanner``); a dearer cell is not a conflict, only a blocked one.

Grid: ``(row, col)`` cells of a ``planner.core.frames.GridFrame`` (row 0 north), a crop of the
plan's pixel grid whose metres agree with the site frame (x east, y north).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import cv2
import numpy as np

from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.costmap import ArrayLayer, ObstacleLayer, compose

# Route samples per cell when rasterising the planned route for the keep-near bias: dense
# enough that a diagonal segment marks every cell it crosses.
ROUTE_SAMPLES_PER_CELL = 4.0


def segment_samples(a_xy_m: np.ndarray, b_xy_m: np.ndarray, mpp: float) -> np.ndarray:
    """Points ``(n + 1, 2)`` from ``a`` to ``b`` (m, both inclusive), ``ROUTE_SAMPLES_PER_CELL``
    to a cell of ``mpp`` metres: every cell the segment crosses holds one."""
    a, b = np.asarray(a_xy_m, dtype=np.float64), np.asarray(b_xy_m, dtype=np.float64)
    n = max(math.ceil(ROUTE_SAMPLES_PER_CELL * float(np.hypot(*(b - a))) / mpp), 1)
    return a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)


def disc_stencil(radius_m: float, mpp: float) -> np.ndarray:
    """``(k, 2)`` int ``(drow, dcol)`` offsets of the cells whose centre is within
    ``radius_m`` of a cell centre (always including ``(0, 0)``)."""
    n = math.ceil(radius_m / mpp)
    dr, dc = np.mgrid[-n:n + 1, -n:n + 1]
    keep = np.hypot(dr, dc) * mpp <= radius_m + 1e-9  # 1e-9: a cell exactly on the radius counts
    keep[n, n] = True
    return np.stack([dr[keep], dc[keep]], axis=1).astype(np.int64)


def route_bias(frame: GridFrame, route_xy_m: np.ndarray | None, extra: float,
               cap_m: float) -> np.ndarray:
    """float32 ``(rows, cols)`` extra cost per metre: ``extra * min(d / cap_m, 1)`` with ``d``
    the distance (m) from the route ``(K, 2)`` site metres (all zeros without a route or with
    ``extra <= 0``). An 8-connected grid has many routes of equal cost (any staircase in the
    parallelogram between two points); with this bias a replan around one rock rejoins the
    planned route once past the obstacle instead of picking one tens of metres from it."""
    bias = np.zeros(frame.shape, dtype=np.float32)
    if route_xy_m is None or extra <= 0:
        return bias
    p = np.asarray(route_xy_m, dtype=np.float64)
    on = np.zeros(frame.shape, dtype=np.uint8)
    for a, b in itertools.pairwise(p):
        rc = frame.xy_to_rc(segment_samples(a, b, frame.mpp))
        rc = rc[frame.inside_rc(rc)]
        on[rc[:, 0], rc[:, 1]] = 1
    if not on.any():
        return bias
    d = cv2.distanceTransform(np.where(on > 0, 0, 255).astype(np.uint8), cv2.DIST_L2,
                              cv2.DIST_MASK_PRECISE) * frame.mpp
    # float32 throughout, as the costmap is: 1 + this rounds exactly as the sum of the layers.
    return (np.float32(extra) * np.minimum(d / cap_m, 1.0)).astype(np.float32)


@dataclass(frozen=True)
class HazardLayer:
    """The local map's hazards on the global grid: ``lethal`` cells and the local planner's
    ``veto`` cells (both updated in place by ``RoverMap``) are impassable, ``extra`` adds a
    cost per metre around hazards. A ``planner.costmap.Layer``."""

    lethal: np.ndarray
    extra: np.ndarray
    veto: np.ndarray
    name: str = "local hazards"

    def apply(self, cost: np.ndarray) -> None:
        if not (self.lethal.shape == self.extra.shape == self.veto.shape == cost.shape):
            raise InputError(f"cost layer {self.name!r} has shape {self.lethal.shape}, "
                             f"expected {cost.shape}")
        cost += self.extra
        cost[self.lethal | self.veto] = np.inf


def _terrain_extra(prior_cost: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray:
    """Cost per metre above the base of a planner costmap (0 where blocked or absent)."""
    if prior_cost is None:
        return np.zeros(shape, dtype=np.float32)
    c = np.asarray(prior_cost, dtype=np.float32)
    if c.shape != tuple(shape):
        raise InputError(f"rover map prior_cost: expected shape {tuple(shape)}, got {c.shape}")
    return np.where(np.isfinite(c), np.maximum(c - 1.0, 0.0), 0.0).astype(np.float32)


class RoverMap:
    """The rover's global costmap: prior C-space, keep-near bias and the local map's hazards
    (see the module doc). ``prior_obstacle``: bool ``(rows, cols)`` on ``frame`` (True =
    blocked). A hazard point blocks the cells whose centre lies within ``inflate_m`` of it
    (the rover's centre may not come nearer, whatever its heading) and adds up to
    ``soft_cost`` per metre, falling linearly to 0 at ``soft_m``, so routes keep clear of
    hazards where they can (the local planner checks the real footprint).
    ``blocked`` is the union of the prior and the lethal cells (what the searches avoid);
    ``detected`` the cells holding at least one hazard point."""

    def __init__(self, prior_obstacle: np.ndarray, frame: GridFrame, inflate_m: float,
                 keep_near_xy_m: np.ndarray | None = None, keep_near_cost: float = 0.1,
                 keep_near_cap_m: float = 10.0, soft_m: float | None = None,
                 soft_cost: float = 2.0, prior_cost: np.ndarray | None = None) -> None:
        prior = np.asarray(prior_obstacle, dtype=bool)
        if prior.shape != tuple(frame.shape):
            raise InputError(f"rover map: expected shape {frame.shape}, got {prior.shape}")
        if not inflate_m >= 0:
            raise InputError(f"inflate_m: expected >= 0 m, got {inflate_m}")
        soft = float(inflate_m if soft_m is None else soft_m)
        if not (soft >= inflate_m and soft_cost >= 0):
            raise InputError(f"soft_m: expected >= inflate_m and soft_cost >= 0, got {soft_m}, "
                             f"{soft_cost}")
        if not keep_near_cap_m > 0:
            raise InputError(f"keep_near_cap_m: expected > 0 m, got {keep_near_cap_m}")
        self.frame = frame
        self.mpp = float(frame.mpp)
        self.inflate_m = float(inflate_m)
        self.soft_m = soft
        self.soft_cost = float(soft_cost)
        self.prior = prior
        self.prior_layer = ObstacleLayer(prior, name="prior C-space")
        # The orbital terrain cost the plan was made on (its costmap less the base cost; its
        # blocked cells are in the prior C-space): replans keep off the slopes it avoided.
        self.terrain_layer = ArrayLayer(_terrain_extra(prior_cost, frame.shape), 1.0,
                                        name="orbital terrain cost")
        self.keep_near_layer = ArrayLayer(
            route_bias(frame, keep_near_xy_m, keep_near_cost, keep_near_cap_m), 1.0,
            name="keep near the plan")
        self.hazard_layer = HazardLayer(np.zeros(frame.shape, dtype=bool),
                                        np.zeros(frame.shape, dtype=np.float32),
                                        np.zeros(frame.shape, dtype=bool))
        # Distance (m) from each cell centre to the nearest hazard point fused so far.
        self.hazard_dist_m = np.full(frame.shape, np.inf, dtype=np.float32)
        self.blocked = prior.copy()
        self.detected = np.zeros(frame.shape, dtype=bool)
        # Cells the rover's centre has driven through (``mark_driven``).
        self.driven = np.zeros(frame.shape, dtype=bool)
        # Epoch at which each cell was blocked by a hazard (0: never / prior).
        self.stamp = np.zeros(frame.shape, dtype=np.int32)
        self.epoch = 0
        n = math.ceil(soft / self.mpp) + 1
        dr, dc = np.mgrid[-n:n + 1, -n:n + 1]
        self._offsets = np.stack([dr.ravel(), dc.ravel()], axis=1).astype(np.int64)
        self.cells_blocked_by_detection = 0
        self.points_ingested = 0
        self.vetoed = 0

    @property
    def layers(self) -> tuple[ArrayLayer, ArrayLayer, ObstacleLayer, HazardLayer]:
        return self.terrain_layer, self.keep_near_layer, self.prior_layer, self.hazard_layer

    def costmap(self) -> np.ndarray:
        """float32 cost per metre (a new array): the composition of ``layers``."""
        return compose(self.layers, self.frame.shape)

    def cost_at(self, cells_rc: np.ndarray) -> np.ndarray:
        """Cost per metre of cells ``(k, 2)``, as ``costmap()`` has them (float32)."""
        r, c = cells_rc[:, 0], cells_rc[:, 1]
        cost = (1.0 + self.terrain_layer.values[r, c].astype(np.float64)
                + self.keep_near_layer.values[r, c].astype(np.float64)
                + self.hazard_layer.extra[r, c].astype(np.float64)).astype(np.float32)
        cost[self.blocked[r, c]] = np.inf
        return cost

    def ingest(self, points_m: np.ndarray) -> np.ndarray:
        """Fuse hazard points ``(K, >=2)`` (site m; z ignored). Returns the ``(k, 2)`` cells
        whose cost changed (newly blocked, or dearer)."""
        pts = np.atleast_2d(np.asarray(points_m, dtype=np.float64))
        empty = np.zeros((0, 2), dtype=np.int64)
        if len(pts) == 0:
            return empty
        self.points_ingested += len(pts)
        frame = self.frame
        xy = pts[:, :2]
        rc0 = frame.xy_to_rc(xy)
        on = frame.inside_rc(rc0)
        self.detected[rc0[on, 0], rc0[on, 1]] = True
        cand = (rc0[:, None, :] + self._offsets[None, :, :]).reshape(-1, 2)
        src = np.repeat(np.arange(len(pts)), len(self._offsets))
        ok = frame.inside_rc(cand)
        cand, src = cand[ok], src[ok]
        d = np.hypot(*(frame.rc_to_xy(cand) - xy[src]).T)
        near = d <= self.soft_m + 1e-9
        cand, d = cand[near], d[near].astype(np.float32)
        if len(cand) == 0:
            return empty
        flat = cand[:, 0] * frame.cols + cand[:, 1]
        dist = self.hazard_dist_m.ravel()
        old = dist[flat].copy()
        np.minimum.at(dist, flat, d)
        cells = np.unique(flat[dist[flat] < old])
        if len(cells) == 0:
            return empty
        r, c = cells // frame.cols, cells % frame.cols
        dnew = self.hazard_dist_m[r, c]
        lethal = dnew <= self.inflate_m + 1e-6
        band = max(self.soft_m - self.inflate_m, 1e-9)
        # A cell the rover has driven through stays passable, at the band's dearest.
        passed = self.driven[r, c]
        extra = np.where(lethal, np.where(passed, self.soft_cost, 0.0), self.soft_cost * np.clip(
            1.0 - (dnew - self.inflate_m) / band, 0.0, 1.0)).astype(np.float32)
        lethal &= ~passed
        hz = self.hazard_layer
        hz.extra[r, c] = np.maximum(hz.extra[r, c], extra)
        newly = lethal & ~self.blocked[r, c]
        self.epoch += 1
        if newly.any():
            hz.lethal[r[newly], c[newly]] = True
            self.blocked[r[newly], c[newly]] = True
            self.stamp[r[newly], c[newly]] = self.epoch
            self.cells_blocked_by_detection += int(newly.sum())
        return np.stack([r, c], axis=1).astype(np.int64)

    def add_cost(self, cells_rc: np.ndarray, cost: float) -> np.ndarray:
        """Make cells ``(k, 2)`` cost at least ``cost`` extra per metre (steep ground the local
        map found: dear, not impassable, so a route may still cross it where it must, e.g.
        off a steep landing site; the local planner holds the hard limit). Returns the cells
        whose cost rose."""
        rc = np.asarray(cells_rc, dtype=np.int64).reshape(-1, 2)
        rc = rc[self.frame.inside_rc(rc)]
        extra = self.hazard_layer.extra
        rc = rc[extra[rc[:, 0], rc[:, 1]] < cost] if len(rc) else rc
        if len(rc):
            extra[rc[:, 0], rc[:, 1]] = np.float32(cost)
        return rc

    def _new_cells(self, cells_rc: np.ndarray, already: np.ndarray) -> np.ndarray:
        """The distinct cells of ``cells_rc`` ``(k, 2)`` on the grid where ``already`` (a bool
        grid) is False, in row-major order."""
        rc = np.asarray(cells_rc, dtype=np.int64).reshape(-1, 2)
        rc = rc[self.frame.inside_rc(rc)]
        if len(rc) == 0:
            return rc
        rc = np.unique(rc, axis=0)
        return rc[~already[rc[:, 0], rc[:, 1]]]

    def veto(self, cells_rc: np.ndarray) -> np.ndarray:
        """Block cells ``(k, 2)`` the local planner found it cannot drive through (footprint
        and terrain checked on the local map). Returns those newly blocked."""
        rc = self._new_cells(cells_rc, self.blocked)
        if len(rc) == 0:
            return rc
        self.epoch += 1
        self.hazard_layer.veto[rc[:, 0], rc[:, 1]] = True
        self.blocked[rc[:, 0], rc[:, 1]] = True
        self.stamp[rc[:, 0], rc[:, 1]] = self.epoch
        self.vetoed += len(rc)
        return rc

    def mark_driven(self, cells_rc: np.ndarray) -> np.ndarray:
        """The rover's centre has driven through cells ``(k, 2)``: a hazard's inflation (a
        bound for every heading) no longer blocks them, they cost ``soft_cost`` extra instead.
        Held-out runs boxed in at k = 0.08 found no route from where they stood (D* Lite
        expanded 2 to 10 cells): the cells they had come by were lethal since, so the way back
        out of the pocket was shut on the map that should lead out of it. Prior and veto cells
        stay blocked; the footprint check still judges every motion. Returns the cells whose
        cost fell."""
        rc = self._new_cells(cells_rc, self.driven)
        if len(rc) == 0:
            return rc
        r, c = rc[:, 0], rc[:, 1]
        self.driven[r, c] = True
        hz = self.hazard_layer
        free = hz.lethal[r, c]
        r, c = r[free], c[free]
        hz.lethal[r, c] = False
        hz.extra[r, c] = np.maximum(hz.extra[r, c], np.float32(self.soft_cost))
        self.blocked[r, c] = self.prior[r, c] | hz.veto[r, c]
        return np.stack([r, c], axis=1).astype(np.int64)

    def clear_vetoes(self) -> np.ndarray:
        """Lift every veto (after a recovery the rover sees the place afresh); returns the
        cells ``(k, 2)`` whose cost fell."""
        hz = self.hazard_layer
        rc = np.argwhere(hz.veto)
        if len(rc):
            hz.veto[:] = False
            r, c = rc[:, 0], rc[:, 1]
            self.blocked[r, c] = self.prior[r, c] | hz.lethal[r, c]
        return rc.astype(np.int64)

    def near_detection(self, xy_m: tuple[float, float], radius_m: float) -> bool:
        """True when a detected obstacle cell lies within ``radius_m`` of ``xy_m``."""
        r, c = (int(v) for v in self.frame.xy_to_rc(np.asarray(xy_m, dtype=np.float64)))
        n = math.ceil(radius_m / self.mpp)
        rows, cols = self.frame.shape
        r0, r1, c0, c1 = max(r - n, 0), min(r + n + 1, rows), max(c - n, 0), min(c + n + 1, cols)
        if r0 >= r1 or c0 >= c1:
            return False
        win = self.detected[r0:r1, c0:c1]
        if not win.any():
            return False
        rr, cc = np.nonzero(win)
        return bool((np.hypot(rr + r0 - r, cc + c0 - c).min() * self.mpp) <= radius_m)

    def nearest_free(self, xy_m: np.ndarray, within_m: float) -> tuple[tuple[int, int], bool]:
        """The cell under ``xy_m`` (clamped to the grid) if free, else the nearest free cell
        centre within ``within_m``; the flag says a different cell was chosen. When there is
        none, the (blocked) cell under ``xy_m``."""
        frame = self.frame
        rc = frame.xy_to_rc(xy_m)
        rows, cols = frame.shape
        r = int(np.clip(rc[0], 0, rows - 1))
        c = int(np.clip(rc[1], 0, cols - 1))
        if not self.blocked[r, c]:
            return (r, c), False
        n = math.ceil(within_m / self.mpp)
        r0, r1, c0, c1 = max(r - n, 0), min(r + n + 1, rows), max(c - n, 0), min(c + n + 1, cols)
        rr, cc = np.nonzero(~self.blocked[r0:r1, c0:c1])
        if len(rr) == 0:
            return (r, c), False
        fr = frame.m_to_px(xy_m)
        d = np.hypot(rr + r0 - fr[1], cc + c0 - fr[0])
        k = int(np.argmin(d))
        if d[k] * self.mpp > within_m:
            return (r, c), False
        return (int(rr[k] + r0), int(cc[k] + c0)), True
