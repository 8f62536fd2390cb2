"""Reading the plan product back: ``load_plan`` rebuilds a ``Plan`` from plan.json, its rasters
and arrays without re-planning, checking every field (the format is described in
``planner.plan_io``)."""

from __future__ import annotations

import dataclasses
import json
import math
import zipfile
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from planner.candidates import Candidates
from planner.config import GoalConfig, MissionConfig, TerrainConfig, config_from_dict
from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.core.illumination import Illumination
from planner.core.raster import MAX_PIXELS, MPP_RANGE
from planner.costmap import ObstacleLayer, compose
from planner.goals import GoalSites
from planner.objective import Objective, make_objective
from planner.optimize.problem import Evaluation
from planner.optimize.result import OptimizerResult
from planner.optimize.space import build_space
from planner.orbital.hazards import HazardMap, HazardRegion
from planner.orbital.hazards.labelling import label_regions
from planner.orbital.pit import pit_from_mask
from planner.plan import Plan
from planner.plan_io.write import (
    COSTMAP_LAYERS,
    LENGTH_TOLERANCE_M,
    PLAN_FILE,
    PLAN_SCHEMA,
    PLAN_SCHEMA_VERSION,
    RASTERS,
    READABLE_VERSIONS,
    TERRAIN_COSTMAP_LAYERS,
)
from planner.site import SiteMap, site_record
from planner.terrain import KINDS, Terrain, TerrainLayers, terrain_layers
from planner.terrain import cost_layers as terrain_cost_layers
from planner.vantage import Vantages, pit_edge
from planner.waypoints import grid_length_m, polyline_length_m

# ---------------------------------------------------------------------------------------------
# reading: every defect is one InputError line naming plan.json and the field


def load_plan(path: str | Path) -> Plan:
    """The ``Plan`` of a plan folder (``path`` is its plan.json or the folder), rebuilt
    without re-planning. Raises ``InputError`` naming plan.json and the field on any defect."""
    p = Path(path)
    if p.is_dir():
        p = p / PLAN_FILE
    if not p.is_file():
        raise InputError(f"{p}: no such file; expected a plan.json written by save_plan")
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: not valid JSON ({str(exc).splitlines()[0]})") from None
    return _Reader(p, doc).plan()


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


class _Reader:
    """One plan.json being read: each accessor checks what it returns."""

    def __init__(self, path: Path, doc: Any) -> None:
        self.path = path
        self.folder = path.parent
        if not isinstance(doc, dict):
            raise self.fail("document", "expected a JSON object")
        self.doc = doc

    def fail(self, field: str, what: str) -> InputError:
        return InputError(f"{self.path}: {field}: {what}")

    def get(self, dotted: str, kind: type | tuple[type, ...] = object) -> Any:
        node: Any = self.doc
        for key in dotted.split("."):
            if not isinstance(node, dict) or key not in node:
                raise self.fail(dotted, "missing")
            node = node[key]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if not isinstance(node, kinds) or (isinstance(node, bool) and bool not in kinds):
            names = " or ".join(k.__name__ for k in kinds)
            raise self.fail(dotted, f"expected {names}, got {node!r}"[:200])
        return node

    def number(self, dotted: str, lo: float = -math.inf, hi: float = math.inf, *,
               integer: bool = False, value: Any = None) -> float:
        v = self.get(dotted) if value is None else value
        ok = isinstance(v, int) if integer else _is_number(v)
        if not ok or isinstance(v, bool) or not math.isfinite(v) or not lo <= v <= hi:
            kind = "an integer" if integer else "a finite number"
            raise self.fail(dotted, f"expected {kind} in [{lo:g}, {hi:g}], got {v!r}")
        return int(v) if integer else float(v)

    def points(self, dotted: str, min_len: int, cells: bool = False,
               single: bool = False) -> np.ndarray:
        """``(K, 2)`` pixel ``(col, row)`` inside the frame as ``(row, col)`` (int cells when
        ``cells``; ``single``: one ``[col, row]``)."""
        raw = self.get(dotted, list)
        if single:
            raw = [raw]
        try:
            a = np.array(raw, dtype=np.float64)
        except (TypeError, ValueError):
            raise self.fail(dotted, "expected a list of [col, row] pairs") from None
        if a.ndim != 2 or a.shape[1] != 2 or len(a) < min_len:
            raise self.fail(dotted, f"expected ({min_len}+, 2) [col, row] pairs, got shape "
                            f"{a.shape}")
        if not np.isfinite(a).all():
            raise self.fail(dotted, "holds a non-finite coordinate")
        if not self.frame.contains_px(a).all():
            raise self.fail(dotted, f"a point lies outside the {self.frame.cols} x "
                            f"{self.frame.rows} grid")
        rc = a[:, ::-1]
        if cells:
            if not np.all(rc == np.rint(rc)):
                raise self.fail(dotted, "expected whole-pixel cells")
            return rc.astype(np.int64)
        return rc

    def file(self, dotted: str) -> Path:
        name = self.get(dotted, str)
        if name in ("", ".", "..") or Path(name).name != name or "/" in name or "\\" in name:
            raise self.fail(dotted, f"{name!r} is not a plain file name beside plan.json")
        f = self.folder / name
        if f.resolve().parent != self.folder.resolve():
            raise self.fail(dotted, f"{name!r} leaves the plan's folder")
        if not f.is_file():
            raise self.fail(dotted, f"{f} is missing")
        return f

    def raster(self, name: str) -> np.ndarray:
        field = f"rasters.{name}.file"
        f = self.file(field)
        m = cv2.imread(str(f), cv2.IMREAD_UNCHANGED) if f.suffix.lower() == ".png" else None
        if m is None or m.dtype != np.uint8 or m.ndim != 2:
            raise self.fail(field, f"{f.name} is not an 8-bit single-channel PNG")
        if m.shape != self.frame.shape:
            raise self.fail(field, f"{f.name} is {m.shape[1]} x {m.shape[0]}, the frame "
                            f"{self.frame.cols} x {self.frame.rows}")
        if not np.isin(m, (0, 255)).all():
            raise self.fail(field, f"{f.name} holds values other than 0 and 255")
        return m == 255

    # -- the parts -----------------------------------------------------------------------

    def header(self) -> None:
        schema = self.doc.get("schema")
        if schema != PLAN_SCHEMA:
            raise self.fail("schema", f"expected {PLAN_SCHEMA!r}, got {schema!r}")
        v = self.doc.get("schema_version")
        if v not in READABLE_VERSIONS or isinstance(v, bool):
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
                elif _is_number(v):
                    if not math.isfinite(v):
                        raise self.fail(f"optimizer.trace[{i}].{k}", f"not finite: {v!r}")
                elif isinstance(v, list):
                    if not all(_is_number(x) and math.isfinite(x) for x in v):
                        raise self.fail(f"optimizer.trace[{i}].{k}", "expected numbers")
                elif not isinstance(v, bool | str):
                    raise self.fail(f"optimizer.trace[{i}].{k}", f"unexpected {v!r}"[:200])
                row[k] = v
            out.append(row)
        return out

    def arrays(self) -> dict[str, np.ndarray]:
        f = self.file("arrays.file")
        try:
            with np.load(f, allow_pickle=False) as z:
                return {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
            raise self.fail("arrays.file", f"{f.name} is not a readable .npz "
                            f"({type(exc).__name__})") from None

    def array(self, arrays: dict[str, np.ndarray], key: str, shape: tuple,
              kind: str) -> np.ndarray:
        """``arrays[key]`` of ``shape`` (-1 = any) and dtype kind (``"f"``, ``"b"``, ...)."""
        field = f"arrays.file[{key}]"
        if key not in arrays:
            raise self.fail(field, "missing")
        a = arrays[key]
        if (a.ndim != len(shape) or any(s not in (-1, n) for s, n in zip(shape, a.shape,
                                                                         strict=True))
                or a.dtype.kind not in kind):
            raise self.fail(field, f"expected shape {shape} of kind {kind}, got "
                            f"{a.shape} {a.dtype}")
        if a.dtype.kind == "f" and not np.isfinite(a).all():
            raise self.fail(field, "holds non-finite values")
        return a

    def plan(self) -> Plan:
        self.header()
        f = self.frame
        cfg = self.config()
        seed = self.number("seed", 0, 2**63 - 1, integer=True)
        vantage_mode = self.version >= 3 and self.doc.get("vantages") is not None
        objective = make_objective(cfg.objective, cfg.requirement_m, cfg.length_margin_m,
                                   cfg.goal.min_view if vantage_mode else 0.0)
        name = self.get("objective.name", str)
        if name != objective.name:
            raise self.fail("objective.name", f"{name!r} disagrees with the config's "
                            f"{objective.name!r}")
        source = self.get("image.source", str)
        elev = self.get("image.sun_elevation_deg", (int, float, type(None)))
        if elev is not None:
            elev = self.number("image.sun_elevation_deg", 1e-9, 90.0)

        masks = {name: self.raster(name) for name in RASTERS}
        hazard, pit_mask = masks["hazard_mask"], masks["pit_mask"]
        occupancy = hazard | pit_mask
        for name in ("rover_map", "lander_map"):
            if (occupancy & ~masks[name]).any():
                raise self.fail(f"rasters.{name}.file", "does not cover the hazard and pit "
                                "masks: not this plan's configuration space")
        if not pit_mask.any():
            raise self.fail("rasters.pit_mask.file", "the pit mask is empty")
        terrain = self.terrain(cfg)
        expected = COSTMAP_LAYERS if terrain is None else TERRAIN_COSTMAP_LAYERS
        layer_names = self.get("costmap.layers", list)
        if layer_names != expected:
            raise self.fail("costmap.layers", f"{layer_names!r} cannot be rebuilt (expected "
                            f"{expected!r})")
        cost_layers = [ObstacleLayer(masks["rover_map"])]
        if terrain is not None:
            cost_layers += terrain_cost_layers(terrain, cfg.terrain)
        costmap = compose(cost_layers, f.shape)

        pit = pit_from_mask(pit_mask, f.mpp, self.get("pit.method", str))
        got = np.asarray(self.get("pit.center_px", list), dtype=object)
        if got.shape != (2,) or not all(_is_number(v) for v in got) or np.hypot(
                *(np.asarray(got, float) - pit.center_px)) > 1e-6:
            raise self.fail("pit.center_px", f"{got.tolist()!r} is not the pit mask's centre "
                            f"{list(pit.center_px)}")

        arrays = self.arrays()
        n = self.number("candidates.total", 1, 1_000_000, integer=True)
        px = self.array(arrays, "candidates_px", (n, 2), "f")
        viable = self.array(arrays, "candidates_viable", (n,), "b")
        inside = self.array(arrays, "candidates_inside", (n,), "b")
        if (viable & ~inside).any() or int(viable.sum()) != self.number(
                "candidates.viable", 0, n, integer=True):
            raise self.fail("candidates.viable", "disagrees with the viable flags")
        cands = Candidates(px=px, viable=viable, inside=inside)

        hz = self.hazards(arrays, hazard, cfg, f)
        rim = self.points("rim_goals.px", 1, cells=True)
        best = self.route(costmap, objective)
        opt = self.optimizer(arrays, best)
        timings = self.get("timings_s", dict)
        t = {str(k): self.number(f"timings_s.{k}", 0.0, value=v) for k, v in timings.items()}

        goals = self.goals(arrays, rim, pit_mask, terrain, cfg)
        sun, resolution = site_record(self.doc.get("site"), self.fail)
        site = SiteMap(f, hz, pit, occupancy,
                       Illumination(cfg.illumination.sun_elevation_deg,
                                    cfg.illumination.sun_azimuth_deg), source,
                       sun=sun, resolution=resolution)
        space = build_space(costmap, ~np.isfinite(costmap), f.mpp, cands.viable_px, rim,
                            objective)
        notes = [str(n) for n in self.doc.get("notes") or []] if self.version >= 3 else []
        return Plan(f, cfg, seed, objective, best, opt, pit, hz, cands, rim,
                    masks["lander_map"], masks["rover_map"], costmap, t, source, elev, site,
                    space, terrain, goals, notes)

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
