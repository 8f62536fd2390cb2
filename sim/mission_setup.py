"""Setup of a simulated mission, stage by stage (``sim.episode.Mission`` runs them in order):

- ``crop_region``: the mission region, the bounding box of the waypoints and of every rim goal
  site plus a margin on the plan grid: the rover's map frame, and the truth elevation there
  at the scene's cell size (decimated if finer than the wheel radius: finer cells stall the
  rover, NOTES) as the arena's terrain patch;
- ``arena_rocks``: every truth rock in the crop taller than the rover's ground clearance,
  kept within ``corridor_m / 2`` of the planned route, less those under the rover at the LZ
  (the lander's site), plus the hidden rocks put on the route (``sim.hidden_rocks``); with
  which of them are hidden from the planner's map and which lie on the route;
- ``MissionWorlds``: the compiled world(s). MuJoCo pays for each geom on every step, so the
  rocks are split over tile worlds (``sim.world.RockTiles``): each holds the terrain and the
  rocks within reach of its tile, and the rover's state moves between them as it drives
  (``tile_m = 0``: one world holding every rock).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from planner.core.errors import InputError
from planner.core.frames import GridFrame
from sim.arena import Arena, Rocks, TerrainPatch, corridor_mask
from sim.assets import model_path
from sim.hidden_rocks import concat_rocks, hidden_mask, on_route_mask, place_hidden_rocks
from sim.mission_inputs import MissionInputs
from sim.rover import Rover
from sim.world import RockTiles, World

# What a ray from the sensor (on the chassis, within its half-diagonal of the centre) or a
# rover geom can touch reaches this far beyond the sensor range plus the half-diagonal: room
# for the chassis tilting and the contact margin.
REACH_MARGIN_M = 0.5
# A cell count is rounded up only when it exceeds an integer by more than this (so 0.15 m
# wheels on 0.15 m cells keep every cell).
_CEIL_EPS = 1e-9


def rover_geometry() -> dict[str, float]:
    """Clearance, wheel radius, half sizes, half-diagonal and wheel centres (m) of the rover
    model, read from models/rover.xml (before the world exists: rock filtering needs the
    clearance)."""
    m = mujoco.MjModel.from_xml_path(str(model_path("rover.xml")))
    rv = Rover(m, mujoco.MjData(m))
    wheel = m.geom("wheel_fl")
    box = m.geom("chassis_box")
    half_len = max(rv.wheelbase_m / 2 + rv.wheel_radius_m, float(box.pos[0] + box.size[0]))
    half_wid = max(rv.track_m / 2 + float(wheel.size[1]), float(box.size[1]))
    return {"clearance_m": rv.clearance_m, "wheel_radius_m": rv.wheel_radius_m,
            "half_length_m": half_len, "half_width_m": half_wid,
            "half_diagonal_m": math.hypot(half_len, half_wid),
            "wheel_x_m": rv.wheelbase_m / 2, "wheel_y_m": rv.track_m / 2}


def reach_m(sensor_range_m: float, half_diagonal_m: float) -> float:
    """How far from the rover's centre a rock can be touched or seen (m)."""
    return sensor_range_m + half_diagonal_m + REACH_MARGIN_M


@dataclass(frozen=True)
class MissionRegion:
    """The crop: ``px = (r0, r1, c0, c1)`` on the plan grid, ``frame`` its cells (the rover's
    map), ``prior_obstacle`` the planner's rover C-space there (the rover map's prior) and
    ``terrain`` the arena's elevation patch over it."""

    px: tuple[int, int, int, int]
    frame: GridFrame
    prior_obstacle: np.ndarray
    terrain: TerrainPatch
    prior_cost: np.ndarray | None = None  # the planner's costmap there (terrain layers)


def crop_region(inputs: MissionInputs, margin_m: float, wheel_radius_m: float) -> MissionRegion:
    """The bounding box of the waypoints and every rim goal site plus ``margin_m`` on the plan
    grid (see module doc): a rover whose goal is cut off can retarget to any site of the rim."""
    frame = inputs.frame
    mpp = float(frame.mpp)
    pts = inputs.waypoints_m if inputs.rim_goals_m is None else np.vstack(
        [inputs.waypoints_m, inputs.rim_goals_m])
    px = frame.m_to_px(pts)
    pad = margin_m / mpp
    c0 = max(math.floor(px[:, 0].min() - pad), 0)
    c1 = min(math.ceil(px[:, 0].max() + pad) + 1, frame.cols)
    r0 = max(math.floor(px[:, 1].min() - pad), 0)
    r1 = min(math.ceil(px[:, 1].max() + pad) + 1, frame.rows)
    if c1 - c0 < 2 or r1 - r0 < 2:
        raise InputError("route: the waypoints lie outside the plan grid")
    # Heightfield cells no finer than the wheel radius (NOTES: finer cells stall the rover).
    k = max(1, math.ceil(wheel_radius_m / mpp - _CEIL_EPS))
    elev = np.asarray(inputs.elevation_m[r0:r1:k, c0:c1:k], dtype=np.float32)
    # The decimated samples span rows r0 .. r0 + k (h - 1) and columns likewise.
    kept = frame.crop(r0, r0 + k * (elev.shape[0] - 1) + 1, c0, c0 + k * (elev.shape[1] - 1) + 1)
    return MissionRegion((r0, r1, c0, c1), frame.crop(r0, r1, c0, c1),
                         np.asarray(inputs.rover_obstacle[r0:r1, c0:c1], dtype=bool),
                         TerrainPatch(elev, mpp * k, kept.center_xy_m),
                         None if inputs.prior_cost is None
                         else np.asarray(inputs.prior_cost[r0:r1, c0:c1], dtype=np.float32))


@dataclass(frozen=True)
class ArenaRocks:
    """The arena's rocks (geoms ``rock_<i>``, truth first, then placed) and what the report
    says about them: per rock ``placed``, ``hidden`` (not in the planner's map) and
    ``on_route``; ``placed_arc_m`` where along the route the placed ones are;
    ``cleared_at_lz`` truth rocks left out at the LZ; ``truth_in_crop`` truth rocks taller than
    the clearance in the crop (before the corridor)."""

    rocks: Rocks
    placed: np.ndarray
    hidden: np.ndarray
    on_route: np.ndarray
    placed_arc_m: np.ndarray
    cleared_at_lz: int
    truth_in_crop: int


def arena_rocks(inputs: MissionInputs, region: MissionRegion, geometry: dict[str, float],
                corridor_m: float, lz_clear_m: float, hidden_rocks: int,
                hidden_d_m: tuple[float, float], hidden_min_end_m: float,
                rng: np.random.Generator) -> ArenaRocks:
    """Truth rocks in the crop and corridor, less the LZ's, plus ``hidden_rocks`` placed on
    the route (see module doc)."""
    route = inputs.waypoints_m
    xmin, xmax, ymin, ymax = region.terrain.bounds_m
    tr = inputs.rocks
    inside = (tr.x_m >= xmin) & (tr.x_m <= xmax) & (tr.y_m >= ymin) & (tr.y_m <= ymax)
    tall = tr.height_m > geometry["clearance_m"]
    cand = np.flatnonzero(inside & tall)
    near = corridor_mask(tr.x_m[cand], tr.y_m[cand], route, corridor_m,
                         tr.diameter_m[cand] / 2.0) if len(cand) else np.zeros(0, bool)
    truth = tr.subset(cand[near])
    # The lander's site: no rock under the rover at the LZ.
    lz = route[0]
    clear = np.hypot(truth.x_m - lz[0], truth.y_m - lz[1]) > (
        geometry["half_diagonal_m"] + truth.diameter_m / 2.0 + lz_clear_m)
    cleared = int((~clear).sum())
    truth = truth.subset(clear)
    placed_rocks, placed_arc = place_hidden_rocks(route, hidden_rocks, rng, hidden_d_m,
                                                  hidden_min_end_m)
    rocks = concat_rocks(truth, placed_rocks)
    placed = np.r_[np.zeros(len(truth), bool), np.ones(len(placed_rocks), bool)]
    return ArenaRocks(rocks, placed,
                      hidden_mask(rocks, region.prior_obstacle, region.frame, placed),
                      on_route_mask(rocks, route, geometry["half_width_m"]), placed_arc,
                      cleared, int((inside & tall).sum()))


class MissionWorlds:
    """The world the rover is in now (``world``, with ``geom_rock``: the rock index of each
    geom, -1 for others) among the tile worlds of ``RockTiles`` (``tile_m > 0``) or the one
    world holding every rock. ``box`` is ``(xmin, xmax, ymin, ymax)`` of the current tile
    grown by the switching hysteresis (infinite for one world): outside it, ``enter``."""

    def __init__(self, terrain: TerrainPatch, rocks: Rocks, tile_m: float, reach: float,
                 hysteresis_m: float, start_xy_m: tuple[float, float]) -> None:
        self.tiles = (RockTiles(terrain, rocks, tile_m, reach, hysteresis_m)
                      if tile_m > 0 else None)
        self.n_rocks = len(rocks)
        self.switches = 0
        if self.tiles is None:
            w = World(Arena(terrain, rocks if len(rocks) else None))
            to_rock = np.full(w.model.ngeom, -1, dtype=np.int64)
            for i, name in enumerate(w.arena.rock_names):
                to_rock[w.model.geom(name).id] = i
            self.key = None
            self.world, self.geom_rock = w, to_rock
            self.box = (-math.inf, math.inf, -math.inf, math.inf)
        else:
            self.key = self.tiles.key_at(*start_xy_m)
            self._bind(self.key)

    def _bind(self, key: tuple[int, int]) -> None:
        self.world = self.tiles.world(key)
        self.geom_rock = self.tiles.geom_to_rock(key)
        self.box = self.tiles.bounds_m(key, self.tiles.hysteresis_m)

    def enter(self, x_m: float, y_m: float) -> World:
        """Move the rover's state into the world of the tile under ``(x, y)``; returns it."""
        old = self.world
        self.key = self.tiles.key_at(x_m, y_m)
        self._bind(self.key)
        self.world.copy_state(old)
        self.switches += 1
        return self.world

    @property
    def built(self) -> int:
        """Worlds compiled (1 for one world)."""
        return self.tiles.built if self.tiles is not None else 1

    @property
    def most_rocks(self) -> int:
        """Most rock geoms in any one world."""
        return self.tiles.most_rocks if self.tiles is not None else self.n_rocks
