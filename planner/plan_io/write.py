"""Writing the plan product: ``plan_document`` (plan.json's content, ``Plan.to_dict``) and
``save_plan`` (plan.json, its rasters and arrays, atomically). The format is described in
``planner.plan_io``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from planner.core.atomic import atomic_path, atomic_write_json
from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.plan import Plan

PLAN_SCHEMA = "rover-mission/plan"
# 3: the terrain the plan was made on (its elevation file, the layers' limits, slope along the
# route), the goal's mode and view, the vantages, the notes. Version 2 plans still read back.
PLAN_SCHEMA_VERSION = 3
READABLE_VERSIONS = (2, 3)
PLAN_FILE = "plan.json"
ARRAYS_FILE = "plan_arrays.npz"
TERRAIN_FILE = "terrain_m.tif"  # float32 GeoTIFF, metres, on the image grid
# name -> (file, meaning); the rover map keeps its v1 name (the simulator reads it).
RASTERS = {
    "rover_map": ("rover_map.png", "255 = blocked in the rover configuration space"),
    "lander_map": ("lander_map.png", "255 = unsafe LZ centre in the lander configuration space"),
    "hazard_mask": ("hazard_mask.png", "255 = hazard (the map the plan was made on)"),
    "pit_mask": ("pit_mask.png", "255 = the target pit"),
}
LENGTH_TOLERANCE_M = 1e-6
# What load_plan can rebuild the costmap from: the rover map alone, or with the terrain.
COSTMAP_LAYERS = ["obstacles"]
TERRAIN_COSTMAP_LAYERS = ["obstacles", "slope", "step"]
PROFILE_DECIMALS = 2


# ---------------------------------------------------------------------------------------------
# writing


def _pt(f: GridFrame, rc: tuple[int, int]) -> dict[str, list[float]]:
    px = [float(rc[1]), float(rc[0])]
    return {"px": px, "m": [round(float(v), 3) for v in f.px_to_m(np.array(px))]}


def _line(f: GridFrame, rc: np.ndarray) -> dict[str, list]:
    px = np.asarray(rc, float).reshape(-1, 2)[:, ::-1]
    return {"px": np.round(px, 3).tolist(), "m": np.round(f.px_to_m(px), 3).tolist()}


def _finite_or_none(v: Any) -> Any:
    """JSON has no infinity: an unreachable candidate's energy and length are written null."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, list | tuple):
        return [_finite_or_none(x) for x in v]
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.floating):
        return _finite_or_none(float(v))
    return v


def _terrain_section(plan: Plan) -> dict[str, Any] | None:
    """What the plan knows of the terrain: where the elevation came from, the limits it was
    judged by, and the slope along the route."""
    layers = plan.terrain
    if layers is None:
        return None
    t, rt, cfg = layers.terrain, plan.route_terrain, plan.config
    worst_i = int(np.argmax(rt.slope_deg)) if len(rt.slope_deg) else 0
    worst_rc = _route_point_rc(plan, float(rt.arc_m[worst_i]) if len(rt.arc_m) else 0.0)
    return {
        "kind": t.kind, "source": t.source, "trust": t.trust,
        "layers": ["rover_slope", "step", "lander_slope", "wall"],
        "rover_baseline_m": cfg.terrain.rover_baseline_m,
        "lander_footprint_m": cfg.lander.footprint_m,
        "rated_slope_deg": layers.rated_slope_deg,
        "slope_limit_deg": layers.slope_limit_deg,
        "max_step_m": layers.max_step_m,
        "lander_max_slope_deg": layers.lander_max_slope_deg,
        "wall_slope_deg": layers.wall_slope_deg,
        "wall_fraction": float(layers.wall.mean()),
        "impassable_fraction": float(layers.impassable.mean()),
        "lz_slope_deg": float(layers.lander_slope_deg[plan.lz_rc]),
        "goal_slope_deg": float(layers.rover_slope_deg[plan.goal_rc]),
        "route": {
            "worst_slope_deg": rt.worst_slope_deg,
            "worst_at_m": rt.worst_at_m,
            "worst_at": {"px": [float(worst_rc[1]), float(worst_rc[0])],
                         "m": [round(float(v), 3) for v in plan.frame.rc_to_xy(worst_rc)]},
            "m_above_deg": {str(a): round(rt.distance_above_m(a), 3) for a in (10, 15, 20)},
            "m_above_limit": round(rt.distance_above_m(layers.slope_limit_deg), 3),
            "max_step_m": float(rt.step_m.max()) if len(rt.step_m) else 0.0,
            "profile": {"arc_m": np.round(rt.arc_m, PROFILE_DECIMALS).tolist(),
                        "slope_deg": np.round(rt.slope_deg, PROFILE_DECIMALS).tolist()},
        },
    }


def _route_point_rc(plan: Plan, arc_m: float) -> np.ndarray:
    """The (row, col) point ``arc_m`` along the waypoint polyline."""
    p = np.asarray(plan.best.polyline_rc, float)
    if len(p) < 2:
        return p[0]
    seg = np.hypot(*np.diff(p, axis=0).T) * plan.frame.mpp
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    return np.array([np.interp(arc_m, cum, p[:, 0]), np.interp(arc_m, cum, p[:, 1])])


def _goal_section(plan: Plan) -> dict[str, Any]:
    out = {**_pt(plan.frame, plan.best.goal_rc),
           "mode": plan.goals.mode if plan.goals is not None else "nearest-rim"}
    v = plan.goals.vantages if plan.goals is not None else None
    if v is not None:
        k = np.flatnonzero((v.cells_rc[:, 0] == plan.goal_rc[0])
                           & (v.cells_rc[:, 1] == plan.goal_rc[1]))
        out["view"] = float(v.view[k[0]]) if len(k) else None
        out["edge_m"] = float(v.edge_m[k[0]]) if len(k) else None
    return out


def _vantage_section(plan: Plan) -> dict[str, Any] | None:
    v = plan.goals.vantages if plan.goals is not None else None
    if v is None:
        return None
    return {"candidates": len(v.cells_rc), "meeting_min_view": int(v.ok.sum()),
            "min_view": v.min_view, "best_view": float(v.view.max()),
            "mast_height_m": v.mast_height_m, "pit_surface_samples": len(v.targets_rc),
            "view": "fraction of the pit's floor and walls (by surface area, on the DTM) in "
                    "line of sight of the camera"}


def plan_document(plan: Plan, with_trace: bool = True) -> dict[str, Any]:
    """plan.json's content for ``plan`` (``Plan.to_dict``), without the file names."""
    f, b, hz = plan.frame, plan.best, plan.hazards
    pit_m = f.px_to_m(np.asarray(plan.pit.center_px, float))
    trace = [{k: _finite_or_none(v) for k, v in t.items()} for t in plan.optimizer.trace]
    return {
        "schema": PLAN_SCHEMA,
        "schema_version": PLAN_SCHEMA_VERSION,
        "frame": {
            "pixel": "(col, row), row 0 at the top (north), pixel centres at integers",
            "site_m": "ENU metres: x east, y north, origin at the image centre",
            "shape_rows_cols": [f.rows, f.cols], "mpp": f.mpp,
            "center_xy_m": list(f.center_xy_m),
        },
        "image": {"source": plan.source, "sun_elevation_deg": plan.sun_elevation_deg},
        "seed": plan.seed,
        "config": plan.config.to_dict(),
        "objective": {"name": plan.objective.name,
                      "requirement_m": plan.objective.requirement_m,
                      "target_m": plan.objective.target_m, "energy_m": b.energy,
                      "meets_requirement": plan.objective.meets_requirement(
                          b.polyline_length_m)},
        "optimizer": {"name": plan.optimizer.name,
                      "paths_evaluated": plan.optimizer.evaluations,
                      "trace": trace if with_trace else []},
        "lz": {**_pt(f, b.start_rc), "diameter_m": plan.config.lander.diameter_m},
        "goal": _goal_section(plan),
        "vantages": _vantage_section(plan),
        "terrain": _terrain_section(plan),
        "notes": list(plan.notes),
        "route": {"start_index": b.start_index, "expanded": b.expanded},
        "pit": {"center_px": [float(v) for v in plan.pit.center_px],
                "center_m": [round(float(v), 3) for v in pit_m],
                "equivalent_diameter_m": float(plan.pit.equivalent_diameter_m),
                "method": plan.pit.method, "rim_goals": len(plan.rim_goals_rc)},
        # every goal site: a rover that finds its goal cut off retargets along the rim
        "rim_goals": _line(f, plan.rim_goals_rc),
        "lengths_m": {"polyline": b.polyline_length_m, "grid": b.grid_length_m,
                      "cost": b.cost_m,
                      "straight": float(np.hypot(*np.subtract(b.start_rc, b.goal_rc)) * f.mpp)},
        "waypoints": _line(f, b.polyline_rc),
        "grid_path": _line(f, b.path_rc),
        "costmap": {"layers": TERRAIN_COSTMAP_LAYERS if plan.terrain is not None
                    else COSTMAP_LAYERS},
        "candidates": {"total": len(plan.candidates.viable),
                       "inside_image": int(plan.candidates.inside.sum()),
                       "viable": int(plan.candidates.viable.sum())},
        "hazards": {"regions": len(hz.regions),
                    "occupied_fraction": float(hz.occupancy.mean()),
                    "detector": "mser" if hz.params is not None else "mask",
                    "sun_azimuth_deg": hz.sun_azimuth_deg,
                    "sun_elevation_deg": hz.sun_elevation_deg,
                    "noise_sigma": _finite_or_none(float(hz.noise_sigma)),
                    "counts": {k: int(v) for k, v in hz.counts.items()}},
        "timings_s": {k: round(v, 4) for k, v in plan.timings_s.items()},
        # what the image could and could not tell: the sun used (given or estimated) and the
        # smallest hazard it resolves (planner.site.SiteMap.record)
        "site": None if plan.site is None else plan.site.record(),
    }


def _write_png(path: Path, mask: np.ndarray) -> Path:
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), np.asarray(mask, dtype=bool).astype(np.uint8) * 255):
            raise OSError(f"could not write {path}")
    return path


def _write_terrain(path: Path, plan: Plan) -> Path:
    """The elevation the plan was made on, a float32 GeoTIFF with its pixel scale (what
    ``planner.orbital.dem.load_dem`` reads back)."""
    import tifffile

    from planner.core.raster import GEOTIFF_PIXEL_SCALE_TAG

    mpp = plan.frame.mpp
    tags = [(GEOTIFF_PIXEL_SCALE_TAG, "d", 3, (mpp, mpp, 0.0), True)]
    with atomic_path(path) as tmp:
        tifffile.imwrite(tmp, plan.terrain.terrain.elevation_m, photometric="minisblack",
                         extratags=tags)
    return path


def _arrays(plan: Plan) -> dict[str, np.ndarray]:
    c, hz = plan.candidates, plan.hazards
    out = {"candidates_px": np.asarray(c.px, np.float64), "candidates_viable": c.viable,
           "candidates_inside": c.inside,
           "hazard_center_px": np.array([r.center_px for r in hz.regions],
                                        np.float64).reshape(-1, 2)}
    for key in ("kind", "polarity"):
        out[f"hazard_{key}"] = np.array([getattr(r, key) for r in hz.regions], dtype=str)
    for key in ("has_dark", "has_bright"):
        out[f"hazard_{key}"] = np.array([getattr(r, key) for r in hz.regions], dtype=bool)
    v = plan.goals.vantages if plan.goals is not None else None
    if v is not None:
        out.update({"vantage_cells_rc": v.cells_rc.astype(np.int32), "vantage_view": v.view,
                     "vantage_edge_m": v.edge_m,
                     "vantage_targets_rc": v.targets_rc.astype(np.int32),
                     "vantage_weights": v.weights})
    paths = plan.optimizer.trace_paths or []
    if paths:
        cells = [np.asarray(p, np.int64).reshape(-1, 2) for p in paths if p is not None]
        lengths = [0 if p is None else len(p) for p in paths]
        out["trace_path_present"] = np.array([p is not None for p in paths])
        out["trace_path_offsets"] = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        out["trace_path_cells"] = (np.concatenate(cells) if cells
                                   else np.zeros((0, 2), np.int64)).astype(np.int32)
    return out


def save_plan(plan: Plan, folder: str | Path, provenance: dict | None = None, *,
              overlay: bool = False, image: np.ndarray | None = None) -> dict[str, Path]:
    """Write the plan product into ``folder``: its rasters, ``plan_arrays.npz`` and, last,
    ``plan.json`` (with ``provenance``, what the plan was made from, when given). With
    ``overlay`` also ``plan_overlay.png``, the plan drawn over ``image``. Atomic; returns the
    paths by name."""
    if overlay and image is None:
        raise InputError("save_plan: the overlay needs the image the plan was made on")
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    masks = {"rover_map": plan.rover_obstacle, "lander_map": plan.lander_obstacle,
             "hazard_mask": plan.hazards.occupancy, "pit_mask": plan.pit.mask}
    paths = {name: _write_png(out / RASTERS[name][0], masks[name]) for name in RASTERS}
    with atomic_path(out / ARRAYS_FILE) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **_arrays(plan))
    paths["arrays"] = out / ARRAYS_FILE
    if plan.terrain is not None:
        paths["terrain"] = _write_terrain(out / TERRAIN_FILE, plan)
    if overlay:
        from planner.overlay import draw_plan, write_png

        paths["overlay"] = write_png(out / "plan_overlay.png", draw_plan(image, plan))
    doc = plan_document(plan)
    if provenance is not None:
        doc["provenance"] = provenance
    doc["rasters"] = {name: {"file": fn, "meaning": f"{meaning}, same grid as the image"}
                      for name, (fn, meaning) in RASTERS.items()}
    doc["rover_map"] = doc["rasters"]["rover_map"]  # where the simulator looks for it
    doc["arrays"] = {"file": ARRAYS_FILE,
                     "holds": "LZ candidates and viable flags, hazard region kinds, optimiser "
                              "paths per iteration, scored vantages"}
    if plan.terrain is not None:
        doc["terrain"]["file"] = TERRAIN_FILE
    paths["plan"] = atomic_write_json(out / PLAN_FILE, doc)
    return paths
