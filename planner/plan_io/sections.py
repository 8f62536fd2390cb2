"""The sections of a plan.json, each read and checked against the others and against what
the plan's own files give (the header and frame, the config, the terrain, the masks, the pit,
the candidates, the hazards, the route and its lengths, the optimiser and its trace, the goal
sites): ``SectionReader``, on the field checks of ``planner.plan_io.fields``."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from planner.candidates import Candidates
from planner.config import GoalConfig, MissionConfig, TerrainConfig, config_from_dict
from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.core.raster import MAX_PIXELS, MPP_RANGE
from planner.costmap import ObstacleLayer, compose
from planner.goals import GoalSites
from planner.objective import Objective
from planner.optimize.problem import Evaluation
from planner.optimize.result import OptimizerResult
from planner.orbital.hazards import HazardMap, HazardRegion
from planner.orbital.hazards.labelling import label_regions
from planner.orbital.pit import Pit, pit_from_mask
from planner.plan_io.fields import FieldReader, is_number
from planner.plan_io.write import (
    COSTMAP_LAYERS,
    LENGTH_TOLERANCE_M,
    PLAN_SCHEMA,
    PLAN_SCHEMA_VERSION,
    RASTERS,
    READABLE_VERSIONS,
    TERRAIN_COSTMAP_LAYERS,
)
from planner.terrain import KINDS, Terrain, TerrainLayers, terrain_layers
from planner.terrain import cost_layers as terrain_cost_layers
from planner.vantage import Vantages, pit_edge
from planner.waypoints import grid_length_m, polyline_length_m


class SectionReader(FieldReader):
    """The sections of one plan.json; ``header`` first (it sets the version and the frame)."""

    def header(self) -> None:
        schema = self.doc.get("schema")
        if schema != PLAN_SCHEMA:
            raise self.fail("schema", f"expected {PLAN_SCHEMA!r}, got {schema!r}")
        v = self.doc.get("schema_version")
        if type(v) is not int or v not in READABLE_VERSIONS:  # not 2.0, not true
            hint = ("; version 1 plans carry no rasters to read back: re-run the plan"
                    if v == 1 else "")
            raise self.fail("schema_version", f"expected {PLAN_SCHEMA_VERSION} (or "
                            f"{', '.join(map(str, READABLE_VERSIONS[:-1]))}), got {v!r}{hint}")
        self.version = int(v)
        shape = self.get("frame.shape_rows_cols", list)
        if len(shape) != 2:
            raise self.fail("frame.shape_rows_cols", f"expected [rows, cols], got {shape!r}")
        rows, cols = (self.number("frame.shape_rows_cols", 1, MAX_PIXELS, integer=True,
                                  value=v) for v in shape)
        if rows * cols > MAX_PIXELS:
            raise self.fail("frame.shape_rows_cols", f"{cols} x {rows} is over {MAX_PIXELS:,}")
        mpp = self.number("frame.mpp", *MPP_RANGE)
        centre = self.get("frame.center_xy_m", list)
        if len(centre) != 2:
            raise self.fail("frame.center_xy_m", f"expected [x, y], got {centre!r}")
        cxy = tuple(self.number("frame.center_xy_m", value=v) for v in centre)
        self.frame = GridFrame((rows, cols), mpp, cxy)

    def config(self) -> MissionConfig:
        data = self.get("config", dict)
        try:
            cfg = config_from_dict(data)
        except InputError as exc:
            raise self.fail("config", str(exc).removeprefix("mission config: ")) from None
        if self.version == 2:  # made before terrain and vantages: the paper's planner
            cfg = cfg.replace(terrain=TerrainConfig(source="none"),
                              goal=GoalConfig(mode="nearest-rim"))
        return cfg

    def terrain(self, cfg: MissionConfig) -> TerrainLayers | None:
        """The terrain layers, rebuilt from the elevation file (None: planned without)."""
        node = self.doc.get("terrain") if self.version >= 3 else None
        if node is None:
            return None
        from planner.orbital.dem import load_dem

        kind = self.get("terrain.kind", str)
        if kind not in KINDS:
            raise self.fail("terrain.kind", f"expected one of {KINDS}, got {kind!r}")
        f = self.file("terrain.file")
        try:
            z, _ = load_dem(f, self.frame.shape, self.frame.mpp)
        except InputError as exc:
            raise self.fail("terrain.file", str(exc)) from None
        t = Terrain(z, self.frame, kind, self.get("terrain.source", str),
                    self.get("terrain.trust", str))
        layers = terrain_layers(t, cfg)
        for key in ("slope_limit_deg", "rated_slope_deg", "max_step_m"):
            if abs(self.number(f"terrain.{key}") - getattr(layers, key)) > 1e-9:
                raise self.fail(f"terrain.{key}", "disagrees with the config")
        return layers

    def goals(self, arrays: dict[str, np.ndarray], rim: np.ndarray, pit_mask: np.ndarray,
              layers: TerrainLayers | None, cfg: MissionConfig) -> GoalSites:
        mode = cfg.goal.mode
        edge = pit_edge(pit_mask, layers.wall if layers is not None else None)
        vantages = None
        if "vantage_view" in arrays:
            k = len(self.array(arrays, "vantage_view", (-1,), "f"))
            cells = self.array(arrays, "vantage_cells_rc", (k, 2), "iu").astype(np.int64)
            tgt = self.array(arrays, "vantage_targets_rc", (-1, 2), "iu").astype(np.int64)
            for key, a in (("vantage_cells_rc", cells), ("vantage_targets_rc", tgt)):
                if len(a) and not self.frame.inside_rc(a).all():
                    raise self.fail(f"arrays.file[{key}]", "a cell lies off the grid")
            vantages = Vantages(
                cells, arrays["vantage_view"].astype(np.float64),
                self.array(arrays, "vantage_edge_m", (k,), "f").astype(np.float64), tgt,
                self.array(arrays, "vantage_weights", (len(tgt),), "f").astype(np.float64),
                cfg.goal.mast_height_m, cfg.goal.min_view)
            if not np.array_equal(vantages.goals_rc, rim):
                raise self.fail("rim_goals.px", "are not the vantages that see goal.min_view")
        notes = [str(n) for n in self.doc.get("notes") or []]
        note = next((n for n in notes if n.startswith("goal:")), f"goal: {mode}")
        return GoalSites(rim, mode, edge, vantages, note)

    def trace(self) -> list[dict[str, Any]]:
        trace = self.get("optimizer.trace", list)
        out = []
        for i, t in enumerate(trace):
            if not isinstance(t, dict):
                raise self.fail(f"optimizer.trace[{i}]", "expected an object")
            row = {}
            for k, v in t.items():
                if v is None:  # written for an infinite energy or length
                    v = math.inf
                elif is_number(v):
                    if not math.isfinite(v):
                        raise self.fail(f"optimizer.trace[{i}].{k}", f"not finite: {v!r}")
                elif isinstance(v, list):
                    if not all(is_number(x) and math.isfinite(x) for x in v):
                        raise self.fail(f"optimizer.trace[{i}].{k}", "expected numbers")
                elif not isinstance(v, bool | str):
                    raise self.fail(f"optimizer.trace[{i}].{k}", f"unexpected {v!r}"[:200])
                row[k] = v
            out.append(row)
        return out

    def masks(self) -> dict[str, np.ndarray]:
        """The plan's rasters (``RASTERS``), the C-spaces covering the hazard and pit masks."""
        masks = {name: self.raster(name) for name in RASTERS}
        # The simulator's own pointer to the rover map must be the raster just read.
        if self.get("rover_map", dict) != self.get("rasters.rover_map", dict):
            raise self.fail("rover_map", "expected the same file as rasters.rover_map")
        hazard, pit_mask = masks["hazard_mask"], masks["pit_mask"]
        occupancy = hazard | pit_mask
        for name in ("rover_map", "lander_map"):
            if (occupancy & ~masks[name]).any():
                raise self.fail(f"rasters.{name}.file", "does not cover the hazard and pit "
                                "masks: not this plan's configuration space")
        if not pit_mask.any():
            raise self.fail("rasters.pit_mask.file", "the pit mask is empty")
        return masks

    def costmap(self, rover_map: np.ndarray, terrain: TerrainLayers | None,
                cfg: MissionConfig) -> np.ndarray:
        """The costmap rebuilt from the rover map (and the terrain's cost layers)."""
        expected = COSTMAP_LAYERS if terrain is None else TERRAIN_COSTMAP_LAYERS
        layer_names = self.get("costmap.layers", list)
        if layer_names != expected:
            raise self.fail("costmap.layers", f"{layer_names!r} cannot be rebuilt (expected "
                            f"{expected!r})")
        cost_layers = [ObstacleLayer(rover_map)]
        if terrain is not None:
            cost_layers += terrain_cost_layers(terrain, cfg.terrain)
        return compose(cost_layers, self.frame.shape)

    def pit(self, pit_mask: np.ndarray) -> Pit:
        """The pit rebuilt from its mask, at the centre plan.json gives."""
        pit = pit_from_mask(pit_mask, self.frame.mpp, self.get("pit.method", str))
        got = np.asarray(self.get("pit.center_px", list), dtype=object)
        if got.shape != (2,) or not all(is_number(v) for v in got) or np.hypot(
                *(np.asarray(got, float) - pit.center_px)) > 1e-6:
            raise self.fail("pit.center_px", f"{got.tolist()!r} is not the pit mask's centre "
                            f"{list(pit.center_px)}")
        return pit

    def candidates(self, arrays: dict[str, np.ndarray]) -> Candidates:
        """The LZ candidates and their flags, their counts as plan.json gives them."""
        n = self.number("candidates.total", 1, 1_000_000, integer=True)
        px = self.array(arrays, "candidates_px", (n, 2), "f")
        viable = self.array(arrays, "candidates_viable", (n,), "b")
        inside = self.array(arrays, "candidates_inside", (n,), "b")
        if (viable & ~inside).any() or int(viable.sum()) != self.number(
                "candidates.viable", 0, n, integer=True):
            raise self.fail("candidates.viable", "disagrees with the viable flags")
        return Candidates(px=px, viable=viable, inside=inside)

    def hazards(self, arrays: dict[str, np.ndarray], mask: np.ndarray, cfg: MissionConfig,
                f: GridFrame) -> HazardMap:
        labels, pix, centres, diam_m = label_regions(mask, f.mpp)
        k = len(pix)
        if self.number("hazards.regions", 0, integer=True) != k:
            raise self.fail("hazards.regions", f"expected the {k} regions of the hazard mask")
        stored = self.array(arrays, "hazard_center_px", (k, 2), "f")
        if k and np.abs(stored - centres).max() > 1e-6:
            raise self.fail("arrays.file[hazard_center_px]", "the region table does not match "
                            "the hazard mask")
        table = {key: self.array(arrays, f"hazard_{key}", (k,), kind)
                 for key, kind in (("kind", "U"), ("polarity", "U"), ("has_dark", "b"),
                                   ("has_bright", "b"))}
        regions = [HazardRegion(pixels=pts, center_px=(float(centres[i, 0]),
                                                       float(centres[i, 1])),
                                equivalent_diameter_m=float(diam_m[i]),
                                polarity=str(table["polarity"][i]), kind=str(table["kind"][i]),
                                has_dark=bool(table["has_dark"][i]),
                                has_bright=bool(table["has_bright"][i]))
                   for i, pts in enumerate(pix)]
        detector = self.get("hazards.detector", str)
        if detector not in ("mser", "mask"):
            raise self.fail("hazards.detector", f"expected 'mser' or 'mask', got {detector!r}")
        params = (dataclasses.replace(cfg.hazards,
                                      sun_elevation_deg=cfg.illumination.sun_elevation_deg,
                                      sun_azimuth_deg=cfg.illumination.sun_azimuth_deg)
                  if detector == "mser" else None)
        az = self.get("hazards.sun_azimuth_deg", (int, float, type(None)))
        az = None if az is None else self.number("hazards.sun_azimuth_deg", 0.0, 360.0)
        el = self.get("hazards.sun_elevation_deg", (int, float, type(None)))
        el = None if el is None else self.number("hazards.sun_elevation_deg", 1e-9, 90.0)
        sigma = self.get("hazards.noise_sigma", (int, float, type(None)))
        sigma = math.nan if sigma is None else self.number("hazards.noise_sigma", 0.0)
        counts = self.get("hazards.counts", dict)
        counts = {str(key): self.number(f"hazards.counts.{key}", 0, integer=True, value=v)
                  for key, v in counts.items()}
        return HazardMap(occupancy=labels > 0, labels=labels, regions=regions, mpp=f.mpp,
                         params=params, sun_azimuth_deg=az, noise_sigma=sigma, counts=counts,
                         sun_elevation_deg=el)

    def route(self, costmap: np.ndarray, objective: Objective) -> Evaluation:
        f = self.frame
        lz = tuple(int(v) for v in self.points("lz.px", 1, cells=True, single=True)[0])
        goal = tuple(int(v) for v in self.points("goal.px", 1, cells=True, single=True)[0])
        poly = self.points("waypoints.px", 2)
        path = self.points("grid_path.px", 1, cells=True)
        for field, line in (("waypoints.px", poly), ("grid_path.px", path)):
            if tuple(line[0]) != lz or tuple(line[-1]) != goal:
                raise self.fail(field, "does not run from the LZ to the goal")
        if len(path) > 1 and np.abs(np.diff(path, axis=0)).max() != 1:
            raise self.fail("grid_path.px", "is not 8-connected (one cell per step)")
        if not np.isfinite(costmap[path[:, 0], path[:, 1]]).all():
            raise self.fail("grid_path.px", "crosses a cell blocked in the rover map")
        poly_m, grid_m = polyline_length_m(poly, f.mpp), grid_length_m(path, f.mpp)
        # The move model of the searches (planner.search._kernels): mpp * step * mean cost.
        c = costmap[path[:, 0], path[:, 1]].astype(np.float64)
        step = np.hypot(*np.diff(path, axis=0).T.astype(np.float64))
        cost_m = float(np.sum(f.mpp * step * (c[1:] + c[:-1]) / 2.0))
        for key, value in (("polyline", poly_m), ("grid", grid_m), ("cost", cost_m)):
            stored = self.number(f"lengths_m.{key}", 0.0)
            if abs(stored - value) > LENGTH_TOLERANCE_M * max(1.0, value):
                raise self.fail(f"lengths_m.{key}", f"{stored} m disagrees with the route "
                                f"({value} m)")
        index = self.number("route.start_index", 0, integer=True)
        expanded = self.number("route.expanded", 0, integer=True)
        return Evaluation(index, lz, goal, path, poly, grid_m, poly_m, cost_m,
                          objective.energy(poly_m), expanded)

    def optimizer(self, arrays: dict[str, np.ndarray], best: Evaluation) -> OptimizerResult:
        name = self.get("optimizer.name", str)
        evaluations = self.number("optimizer.paths_evaluated", 0, integer=True)
        trace = self.trace()
        paths: list[Any] = []
        if "trace_path_present" in arrays:
            present = self.array(arrays, "trace_path_present", (len(trace),), "b")
            offsets = self.array(arrays, "trace_path_offsets", (len(trace) + 1,), "iu")
            cells = self.array(arrays, "trace_path_cells", (-1, 2), "iu").astype(np.int64)
            if (offsets[0] != 0 or (np.diff(offsets) < 0).any() or offsets[-1] != len(cells)
                    or ((np.diff(offsets) > 0) != present).any()):
                raise self.fail("arrays.file[trace_path_offsets]", "inconsistent with the "
                                "paths")
            if len(cells) and not self.frame.inside_rc(cells).all():
                raise self.fail("arrays.file[trace_path_cells]", "a cell lies off the grid")
            paths = [cells[a:b] if ok else None
                     for a, b, ok in zip(offsets[:-1], offsets[1:], present, strict=True)]
        return OptimizerResult(name, best, evaluations, trace, paths)
