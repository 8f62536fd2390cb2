"""Goals: where on the rim the rover may end, and which goal each start is paired with.

``goal_sites`` gives the goal sites of a plan in one of two modes (``goal.mode``):
- ``"vantage"``: vantages on the rim that see at least ``goal.min_view`` of the pit
  (``planner.vantage``); without terrain to score a view on, every standable site of the band;
- ``"nearest-rim"``: the paper's goals, a one-cell ring ``rover.goal_standoff_m`` back from the
  pit edge, free for the rover (``rim_goal_cells``), for the Table I reproduction.
When no site is left it raises an ``InputError`` that says what would open the rim: the
stand-off at which standable ground begins, the slope limit at which the band becomes
passable, the view the best vantage has.

``nearest_goals``: each start's Euclidean-nearest goal (the paper's KNN, k = 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree

from planner.core.errors import InputError
from planner.cspace import clearance_m
from planner.vantage import Vantages, band_cells, pit_edge, score_vantages

if TYPE_CHECKING:
    from planner.config import MissionConfig
    from planner.terrain import TerrainLayers

# How far back from the edge the diagnostics look for ground that would open the rim [m].
DIAGNOSE_REACH_M = 60.0


def nearest_goals(starts_rc: np.ndarray, goals_rc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index into ``goals_rc`` of the nearest goal for every start, and the distance in cells.

    The paper notes this is an approximation: the shortest *path* may end at a neighbouring rim
    cell. The ``field`` optimiser removes that approximation.
    """
    tree = cKDTree(np.asarray(goals_rc, dtype=np.float64))
    dist, idx = tree.query(np.asarray(starts_rc, dtype=np.float64), k=1)
    return idx.astype(np.int64), dist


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
class GoalSites:
    """The goal sites (``cells_rc`` (G, 2) int64), the ``mode`` they were chosen in, the pit
    ``edge`` the stand-off is measured from, the scored ``vantages`` (None when not scored)
    and a one-line ``note`` for the plan."""

    cells_rc: np.ndarray
    mode: str
    edge: np.ndarray
    vantages: Vantages | None
    note: str


def _window(mask: np.ndarray, pad_m: float, mpp: float) -> tuple[int, int, int, int]:
    """``(r0, r1, c0, c1)``: the bounding box of ``mask`` grown by ``pad_m``, on the grid."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    pad = math.ceil(pad_m / mpp)
    return (max(int(rows[0]) - pad, 0), min(int(rows[-1]) + pad + 1, mask.shape[0]),
            max(int(cols[0]) - pad, 0), min(int(cols[-1]) + pad + 1, mask.shape[1]))


def what_opens_the_rim(edge: np.ndarray, hazard_blocked: np.ndarray,
                       layers: TerrainLayers | None, cfg: MissionConfig, mpp: float) -> str:
    """Why no goal site is left near the pit and which setting would open one: the nearest
    stand-off with standable ground, and the slope limit that would make the band passable."""
    d = clearance_m(edge, mpp)
    standoff, search = cfg.rover.goal_standoff_m, cfg.goal.search_m
    reach = (d > 0) & (d <= standoff + search + DIAGNOSE_REACH_M)
    terrain_ok = ~layers.impassable if layers is not None else np.ones_like(edge)
    standable = reach & ~hazard_blocked & terrain_ok
    parts = []
    if standable.any():
        near = float(d[standable].min())
        far_enough = standable & (d > standoff)
        if near > standoff + search:
            parts.append(f"standable ground begins {near:.1f} m back from the edge: raise "
                         f"goal.search_m to {math.ceil(near - standoff):g}")
        elif not far_enough.any():
            parts.append(f"standable ground lies only {near:.1f} m back from the edge: lower "
                         f"rover.goal_standoff_m below it")
    else:
        parts.append(f"no standable ground within {standoff + search + DIAGNOSE_REACH_M:g} m "
                     f"of the edge")
    band = (d > standoff) & (d <= standoff + max(search, mpp)) & ~hazard_blocked
    if layers is not None and band.any():
        s = float(layers.rover_slope_deg[band].min())
        if s > layers.slope_limit_deg:
            need = s + cfg.terrain.slope_margin_deg
            parts.append(f"the band's gentlest ground slopes {s:.1f} deg on the DTM against "
                         f"the planning limit {layers.slope_limit_deg:g} deg: it opens with "
                         f"rover.max_slope_deg >= {math.ceil(need):g} or terrain."
                         f"slope_margin_deg <= {max(cfg.rover.max_slope_deg - s, 0.0):.1f}")
    elif not band.any():
        parts.append(f"hazards (with the rover's margin {cfg.rover.margin_m:g} m) cover the "
                     f"whole band {standoff:g}-{standoff + search:g} m back from the edge: "
                     f"reduce rover.margin_m")
    return "; ".join(parts)


def goal_sites(pit_mask: np.ndarray, blocked: np.ndarray, hazard_blocked: np.ndarray,
               layers: TerrainLayers | None, cfg: MissionConfig, mpp: float) -> GoalSites:
    """The goal sites of a plan (module doc). ``blocked``: impassable for the rover (its
    C-space and the terrain's limits); ``hazard_blocked``: its C-space of the hazards alone
    (for the diagnostics); ``layers``: the terrain's layers (None: no terrain)."""
    wall = layers.wall if layers is not None else None
    edge = pit_edge(pit_mask, wall)
    g = cfg.goal
    if g.mode == "nearest-rim":
        rim = rim_goal_cells(pit_mask, blocked, mpp, cfg.rover.goal_standoff_m)
        if len(rim) == 0:
            raise InputError("no rim goal: the whole pit rim is blocked for the rover at "
                             f"rover.goal_standoff_m = {cfg.rover.goal_standoff_m:g} m; "
                             + what_opens_the_rim(pit_mask, hazard_blocked, layers, cfg, mpp))
        return GoalSites(rim, g.mode, edge, None,
                         f"goal: the paper's nearest rim cell ({len(rim)} rim goal sites)")
    # Vantages and what they see lie within the band around the pit: work on that window.
    r0, r1, c0, c1 = _window(edge, cfg.rover.goal_standoff_m + g.search_m + 2.0 * mpp, mpp)
    win = (slice(r0, r1), slice(c0, c1))
    cells, edge_m = band_cells(edge[win], ~blocked[win], mpp, cfg.rover.goal_standoff_m,
                               g.search_m, g.spacing_m)
    cells = cells + np.array([r0, c0], dtype=np.int64)
    if len(cells) == 0:
        raise InputError(f"no vantage: no standable ground {cfg.rover.goal_standoff_m:g}-"
                         f"{cfg.rover.goal_standoff_m + g.search_m:g} m back from the pit edge; "
                         + what_opens_the_rim(edge, hazard_blocked, layers, cfg, mpp))
    if layers is None:
        return GoalSites(cells, g.mode, edge, None,
                         f"goal: {len(cells)} standable rim sites; their view was not scored "
                         f"(no terrain)")
    v = score_vantages(layers.terrain.elevation_m[win], mpp, edge[win],
                       cells - np.array([r0, c0]), edge_m, g.mast_height_m, g.min_view)
    v = v.shifted(r0, c0)
    if not v.ok.any():
        k = int(np.argmax(v.view))
        raise InputError(f"no vantage sees goal.min_view = {g.min_view:g} of the pit: the best "
                         f"of {len(cells)} standable sites sees {v.view[k]:.3f} from "
                         f"{v.edge_m[k]:.1f} m back (camera {g.mast_height_m:g} m up); lower "
                         f"goal.min_view to {math.floor(v.view[k] * 1000) / 1000:g} or raise "
                         f"goal.mast_height_m")
    return GoalSites(v.goals_rc, g.mode, edge, v,
                     f"goal: {int(v.ok.sum())} of {len(cells)} rim vantages see at least "
                     f"{g.min_view:g} of the pit (best {float(v.view.max()):.2f})")
