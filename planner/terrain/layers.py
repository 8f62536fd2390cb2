"""The terrain's layers for planning, from one elevation grid (``terrain_layers``):

- ``rover_slope_deg``: slope over the rover's footprint (``terrain.rover_baseline_m``): the
  costmap's slope layer, impassable above the planning limit (the rated slope
  ``rover.max_slope_deg`` less ``terrain.slope_margin_deg``);
- ``corridor_slope_deg``: the steepest ``rover_slope_deg`` within ``terrain.corridor_m`` of
  each cell (a grey dilation): what the slope cost grows with, so a route keeps away from
  steep ground by about as far as the rover strays off it when it replans round rocks;
- ``step_m``: the step over the same footprint (``planner.terrain.surface``), impassable above
  ``rover.max_step_m``, a cost below;
- ``lander_slope_deg``: slope over the lander's footprint (``lander.footprint_m``); an LZ whose
  centre tilts more than ``lander.max_slope_deg`` is not viable;
- ``wall``: ground steeper than ``terrain.wall_slope_deg``, crater walls and the pit's, added to
  the workspace ``W`` as hazards (so both configuration spaces grow around them) even where the
  image detector missed them.

All of it is a few whole-grid filter passes (``cv2``); no loop over cells.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from planner.terrain.source import Terrain
from planner.terrain.surface import slope_and_step, slope_deg

# Connected wall specks smaller than this many cells are DTM noise, not walls (a wall worth
# the name is at least a few cells long at the DTM's resolution).
MIN_WALL_CELLS = 4


@dataclass(frozen=True)
class TerrainLayers:
    """The layers of ``terrain`` (float32 / bool grids on its frame) and the limits they were
    judged by (deg, m)."""

    terrain: Terrain
    rover_slope_deg: np.ndarray
    corridor_slope_deg: np.ndarray
    step_m: np.ndarray
    lander_slope_deg: np.ndarray
    wall: np.ndarray
    slope_limit_deg: float  # the plan's limit on rover_slope_deg (rated less the margin)
    rated_slope_deg: float
    max_step_m: float
    lander_max_slope_deg: float
    wall_slope_deg: float
    timings_s: dict[str, float] = field(default_factory=dict)

    @property
    def impassable(self) -> np.ndarray:
        """Cells the rover may not stand on: slope over the limit or a step over the clearance."""
        return (self.rover_slope_deg > self.slope_limit_deg) | (self.step_m > self.max_step_m)

    @property
    def lander_too_steep(self) -> np.ndarray:
        return self.lander_slope_deg > self.lander_max_slope_deg


def _drop_specks(mask: np.ndarray, min_cells: int) -> np.ndarray:
    import cv2

    if not mask.any():
        return mask
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    keep = np.zeros(n, dtype=bool)
    keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= min_cells
    return keep[lab]


def _corridor_max(slope: np.ndarray, radius_m: float, mpp: float) -> np.ndarray:
    """The largest ``slope`` within ``radius_m`` of each cell (a disc grey dilation)."""
    import cv2

    r = round(radius_m / mpp)
    if r < 1:
        return slope
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    return cv2.dilate(slope, disc, borderType=cv2.BORDER_REFLECT_101)


def terrain_layers(terrain: Terrain, config) -> TerrainLayers:
    """The layers of ``terrain`` for a ``planner.config.MissionConfig`` (its ``rover``,
    ``lander`` and ``terrain`` sections)."""
    r, ld, tc = config.rover, config.lander, config.terrain
    z, mpp = terrain.elevation_m, terrain.frame.mpp
    t: dict[str, float] = {}
    t0 = time.perf_counter()
    rover, step = slope_and_step(z, mpp, tc.rover_baseline_m)
    t["rover_slope_step"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    corridor = _corridor_max(rover, tc.corridor_m, mpp)
    t["corridor"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    lander = slope_deg(z, mpp, ld.footprint_m)
    wall = _drop_specks(rover > tc.wall_slope_deg, MIN_WALL_CELLS)
    t["lander_slope_wall"] = time.perf_counter() - t0
    return TerrainLayers(terrain, rover, corridor, step, lander, wall,
                         r.max_slope_deg - tc.slope_margin_deg, r.max_slope_deg, r.max_step_m,
                         ld.max_slope_deg, tc.wall_slope_deg, t)


def slope_along(slope: np.ndarray, polyline_rc: np.ndarray,
                step_cells: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """``(arc_m_in_cells, slope)``: ``slope`` sampled (nearest cell) every ``step_cells``
    along a polyline of ``(row, col)`` cell coordinates; the arc length is in cells (times
    ``mpp`` for metres)."""
    p = np.asarray(polyline_rc, dtype=np.float64).reshape(-1, 2)
    if len(p) < 2:
        r, c = np.rint(p[0]).astype(int) if len(p) else (0, 0)
        return np.zeros(1), np.array([slope[r, c]], dtype=np.float64)
    seg = np.diff(p, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    s = np.arange(0.0, cum[-1], step_cells)
    s = np.append(s, cum[-1])
    rr = np.interp(s, cum, p[:, 0])
    cc = np.interp(s, cum, p[:, 1])
    ri = np.clip(np.rint(rr).astype(int), 0, slope.shape[0] - 1)
    ci = np.clip(np.rint(cc).astype(int), 0, slope.shape[1] - 1)
    return s, slope[ri, ci].astype(np.float64)


def cost_layers(layers: TerrainLayers, terrain_config) -> list:
    """The rover's terrain cost layers (``planner.costmap``): slope (hard at the planning
    limit, the cost growing with the corridor's slope) and step (hard at the clearance)."""
    from planner.costmap import slope_layer, step_layer

    return [slope_layer(layers.rover_slope_deg, layers.slope_limit_deg,
                        terrain_config.slope_cost, layers.corridor_slope_deg),
            step_layer(layers.step_m, layers.max_step_m, terrain_config.step_cost)]
