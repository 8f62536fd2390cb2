"""Map and body coordinates of the plan: site metres -> the image's map coordinates
(``GeoRef``) -> longitude and latitude on the body, where its CRS says which body."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from planner.core.georef import GeoRef

if TYPE_CHECKING:
    from planner.core.frames import GridFrame
    from planner.plan import Plan


def geographic_wkt(crs_wkt: str | None) -> str | None:
    """The WKT of the geographic CRS (lon/lat on the same body and datum) under a projected
    ``crs_wkt``, or None when there is no CRS or none can be found."""
    if crs_wkt is None:
        return None
    from rasterio.crs import CRS

    crs = CRS.from_wkt(crs_wkt)
    if crs.is_geographic:
        return crs.to_wkt()
    wkt = crs.to_wkt()  # WKT1 (GDAL): PROJCS["...", GEOGCS[...], PROJECTION[...], ...]
    start = wkt.find("GEOGCS[")
    if start < 0:
        return None
    depth = 0
    for i in range(start, len(wkt)):
        depth += {"[": 1, "]": -1}.get(wkt[i], 0)
        if depth == 0 and wkt[i] == "]":
            return wkt[start:i + 1]
    return None


def to_lonlat(georef: GeoRef, xy: np.ndarray) -> np.ndarray | None:
    """``(n, 2)`` map ``(x, y)`` -> ``(n, 2)`` degrees ``(lon, lat)`` on the CRS's body, or
    None when the image has no CRS."""
    geo = geographic_wkt(georef.crs_wkt)
    if geo is None:
        return None
    from rasterio.crs import CRS
    from rasterio.warp import transform

    pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    lon, lat = transform(CRS.from_wkt(georef.crs_wkt), CRS.from_wkt(geo), pts[:, 0].tolist(),
                         pts[:, 1].tolist())
    out = np.column_stack([lon, lat])
    return out if np.all(np.isfinite(out)) else None


def site_to_map(georef: GeoRef, frame: GridFrame, xy_m: np.ndarray) -> np.ndarray:
    """Site metres on ``frame`` (the image grid) -> the image's map coordinates."""
    return georef.px_to_map(frame.m_to_px(np.asarray(xy_m, dtype=np.float64)))


def map_coordinates(plan: Plan, georef: GeoRef | None = None) -> dict[str, Any]:
    """plan.json's ``map`` section: the CRS and transform, and the LZ and the goal in map
    coordinates and (where the CRS names the body) longitude and latitude. ``georef`` None:
    the image had none; map coordinates are then the site metres."""
    g = georef if georef is not None else GeoRef.site(plan.frame.shape, plan.frame.mpp)
    pts_px = np.array([plan.best.start_rc[::-1], plan.best.goal_rc[::-1]], np.float64)
    xy = g.px_to_map(pts_px)
    ll = to_lonlat(g, xy)
    units = "site metres (no georeference in the image)" if georef is None else (
        "the CRS's units" if g.has_crs else "the file's transform units (no CRS)")
    out: dict[str, Any] = {**g.to_dict(), "map_units": units}
    for i, key in enumerate(("lz", "goal")):
        out[key] = {"map_xy": [round(float(v), 3) for v in xy[i]],
                    "lon_lat_deg": None if ll is None else [round(float(v), 9) for v in ll[i]]}
    return out
