"""The GIS products of a plan (and of its drive): GeoTIFF rasters with the image's transform
and CRS, one GeoPackage with a layer per kind of feature, and the route as GeoJSON."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.core.atomic import atomic_path, atomic_write_text
from planner.core.georef import GeoRef
from planner.products.geo import geographic_wkt, site_to_map, to_lonlat
from planner.products.geometry import (
    mask_polygons,
    wkb_linestring,
    wkb_point,
    wkb_polygon,
)

if TYPE_CHECKING:
    from planner.orbital.hazards import HazardMap
    from planner.plan import Plan

GPKG_FILE = "plan.gpkg"
ROUTE_GEOJSON = "route.geojson"
# name -> (file, meaning of 255); 0 is free ground everywhere
GEOTIFFS = {
    "hazard_mask": ("hazard_mask.tif", "hazard (MSER detection on the image)"),
    "rover_cspace": ("rover_cspace.tif", "blocked for the rover centre (rover C-space)"),
    "lander_cspace": ("lander_cspace.tif", "unsafe LZ centre (lander C-space)"),
}
LAYERS = ("hazards", "lz_candidates", "route", "goal", "track")


def write_mask_geotiff(path: str | Path, mask: np.ndarray, georef: GeoRef,
                       meaning: str) -> Path:
    """A 0/255 uint8 GeoTIFF of ``mask`` on the image grid (``georef``'s transform and CRS),
    deflate-compressed, atomically."""
    import rasterio
    from rasterio.crs import CRS
    from rasterio.transform import Affine

    m = np.asarray(mask, dtype=bool)
    crs = None if georef.crs_wkt is None else CRS.from_wkt(georef.crs_wkt)
    with atomic_path(path) as tmp:
        with rasterio.open(tmp, "w", driver="GTiff", width=m.shape[1], height=m.shape[0],
                           count=1, dtype="uint8", crs=crs, transform=Affine(*georef.transform),
                           compress="deflate") as ds:
            ds.write(m.astype(np.uint8) * 255, 1)
            ds.update_tags(1, meaning=f"255 = {meaning}; 0 = free")
            ds.set_band_description(1, meaning)
    return Path(path)


def _layer(path: Path, name: str, geoms: list[bytes], fields: dict[str, np.ndarray],
           geometry_type: str, crs_wkt: str | None) -> None:
    import pyogrio.raw

    names = list(fields)
    data = [np.asarray(fields[k]) for k in names]
    with warnings.catch_warnings():  # no CRS is the site-metre case, said in the products
        warnings.filterwarnings("ignore", message="'crs' was not provided")
        pyogrio.raw.write(str(path), np.array(geoms, dtype=object), data, names, layer=name,
                          driver="GPKG", geometry_type=geometry_type, crs=crs_wkt,
                          append=path.exists())


def hazard_features(hazards: HazardMap, georef: GeoRef) -> tuple[list[bytes],
                                                                  dict[str, np.ndarray]]:
    """One polygon per connected hazard of the mask (8-connected; a hazard with a free island
    inside has a hole) in map coordinates, with its cells, their area and the kinds of the
    detected regions whose centres fall in it."""
    import cv2

    _, labels = cv2.connectedComponents(hazards.occupancy.astype(np.uint8), connectivity=8)
    polys, owners = mask_polygons(hazards.occupancy, labels)
    kinds: dict[int, set[str]] = {}
    rows, cols = labels.shape
    for r in hazards.regions:
        c, w = (round(v) for v in r.center_px)
        if 0 <= w < rows and 0 <= c < cols and labels[w, c]:
            kinds.setdefault(int(labels[w, c]), set()).add(str(r.kind))
    sx, sy = georef.pixel_size
    # Every ring through one px_to_map call (elementwise: the same coordinates), then split
    # back: thousands of small calls were most of this function's time.
    sizes = [len(ring) for rings in polys for ring in rings]
    flat = (georef.px_to_map(np.concatenate([r for rings in polys for r in rings]))
            if sizes else np.zeros((0, 2)))
    mapped = iter(np.split(flat, np.cumsum(sizes)[:-1]))
    geoms = [wkb_polygon([next(mapped) for _ in rings]) for rings in polys]
    cells = np.bincount(labels.ravel())[owners] if len(owners) else np.zeros(0, np.int64)
    return geoms, {"component": owners.astype(np.int32), "cells": cells.astype(np.int64),
                   "area_map_units2": cells * sx * sy,
                   "kinds": np.array([",".join(sorted(kinds.get(int(o), ()))) or "mask"
                                      for o in owners], dtype=object)}


def _atomic_gpkg(path: str | Path, fill: Callable[[Path], None]) -> Path:
    """Write a GeoPackage by ``fill(tmp)`` in a private folder beside ``path``, then rename it
    onto ``path`` (GDAL opens an existing file to add layers: no empty temp file for it)."""
    target = Path(path)
    tmpdir = Path(tempfile.mkdtemp(prefix=f".{target.stem}.", dir=target.parent))
    try:
        tmp = tmpdir / target.name
        fill(tmp)
        os.replace(tmp, target)
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)
    return target


def write_hazards_gpkg(path: str | Path, hazards: HazardMap, georef: GeoRef) -> Path:
    """The hazard polygons alone (layer ``hazards``) as a GeoPackage, atomically."""
    geoms, fields = hazard_features(hazards, georef)
    return _atomic_gpkg(path, lambda tmp: _layer(tmp, "hazards", geoms, fields, "Polygon",
                                                 georef.crs_wkt))


def write_gpkg(path: str | Path, plan: Plan, georef: GeoRef,
               track_xy_m: np.ndarray | None = None) -> Path:
    """The plan's vector layers in one GeoPackage (``LAYERS``; ``track`` only with a drive),
    in the image's map coordinates and CRS, atomically."""

    def fill(tmp: Path) -> None:
        crs = georef.crs_wkt
        geoms, fields = hazard_features(plan.hazards, georef)
        _layer(tmp, "hazards", geoms, fields, "Polygon", crs)
        c, b = plan.candidates, plan.best
        xy = georef.px_to_map(np.asarray(c.px, np.float64).reshape(-1, 2))
        _layer(tmp, "lz_candidates", [wkb_point(p) for p in xy],
               {"viable": c.viable.astype(np.int8), "inside": c.inside.astype(np.int8)},
               "Point", crs)
        route = georef.px_to_map(np.asarray(b.polyline_rc, np.float64)[:, ::-1])
        _layer(tmp, "route", [wkb_linestring(route)],
               {"length_m": np.array([b.polyline_length_m]),
                "requirement_m": np.array([float(plan.config.requirement_m)]),
                "waypoints": np.array([len(route)], np.int32)}, "LineString", crs)
        rim = np.asarray(plan.rim_goals_rc, np.float64).reshape(-1, 2)
        pts = np.vstack([np.array([b.goal_rc, b.start_rc], np.float64), rim])[:, ::-1]
        roles = ["goal", "lz"] + ["rim_goal"] * len(rim)
        _layer(tmp, "goal", [wkb_point(p) for p in georef.px_to_map(pts)],
               {"role": np.array(roles, dtype=object)}, "Point", crs)
        if track_xy_m is not None and len(track_xy_m) >= 2:
            track = site_to_map(georef, plan.frame, np.asarray(track_xy_m)[:, :2])
            _layer(tmp, "track", [wkb_linestring(track)],
                   {"points": np.array([len(track)], np.int32)}, "LineString", crs)

    return _atomic_gpkg(path, fill)


def route_geojson(plan: Plan, georef: GeoRef) -> dict[str, Any]:
    """The route as a GeoJSON FeatureCollection: longitude/latitude degrees on the body where
    the CRS allows (RFC 7946 order), else the map coordinates (said in ``coordinates``)."""
    b = plan.best
    route = georef.px_to_map(np.asarray(b.polyline_rc, np.float64)[:, ::-1])
    ll = to_lonlat(georef, route)
    coords = route if ll is None else ll
    what = ("longitude, latitude (deg) on the body of the image's CRS" if ll is not None
            else "map x, y of the image (no CRS: site metres or file units)")
    props = {"length_m": b.polyline_length_m, "requirement_m": float(plan.config.requirement_m),
             "lz_map_xy": route[0].round(3).tolist(), "goal_map_xy": route[-1].round(3).tolist()}
    return {"type": "FeatureCollection", "coordinates": what,
            "crs_wkt": geographic_wkt(georef.crs_wkt) if ll is not None else georef.crs_wkt,
            "features": [{"type": "Feature", "properties": props,
                          "geometry": {"type": "LineString",
                                       "coordinates": np.round(coords, 9).tolist()}}]}


def write_products(folder: str | Path, plan: Plan, georef: GeoRef | None = None,
                   track_xy_m: np.ndarray | None = None,
                   log: Callable[[str], None] | None = None) -> dict[str, Path]:
    """Write the GIS products of ``plan`` into ``folder``: ``GEOTIFFS`` (hazard mask, rover and
    lander C-spaces), ``plan.gpkg`` (``LAYERS``) and ``route.geojson``. ``georef``: the image's
    (None: site metres, no CRS); ``track_xy_m``: the driven ``(n, 2+)`` site-metre track, if
    any. Returns the paths by name; ``log`` gets one line per file."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    g = georef if georef is not None else GeoRef.site(plan.frame.shape, plan.frame.mpp)
    masks = {"hazard_mask": plan.hazards.occupancy, "rover_cspace": plan.rover_obstacle,
             "lander_cspace": plan.lander_obstacle}
    paths = {name: write_mask_geotiff(out / fn, masks[name], g, meaning)
             for name, (fn, meaning) in GEOTIFFS.items()}
    paths["gpkg"] = write_gpkg(out / GPKG_FILE, plan, g, track_xy_m)
    paths["route_geojson"] = atomic_write_text(out / ROUTE_GEOJSON,
                                               json.dumps(route_geojson(plan, g)))
    if log is not None:
        crs = g.authority or ("custom CRS" if g.has_crs else "no CRS, site metres")
        for name, p in paths.items():
            log(f"{name:>13}: {p} ({crs})")
    return paths
