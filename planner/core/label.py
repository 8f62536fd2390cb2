"""The sun of an image from its label (PDS3, PDS4, ISIS3 as GDAL exposes them): LROC-style
``INCIDENCE_ANGLE``, ``SUB_SOLAR_AZIMUTH`` and ``NORTH_AZIMUTH`` keywords (ISIS3 spellings
``IncidenceAngle``, ``SubSolarAzimuth``, ``NorthAzimuth`` too), wherever they sit in the label.

PDS azimuths are measured clockwise in the image plane from the sample axis ("3 o'clock"), so
the sun's azimuth from north (the project's convention, ``planner.core.illumination``) is
``SUB_SOLAR_AZIMUTH - NORTH_AZIMUTH``. A map-projected image with no ``NORTH_AZIMUTH`` is north
up (north at 270 deg); an unprojected one without it leaves the azimuth unknown.
"""

from __future__ import annotations

import json
import math
from typing import Any

from planner.core.errors import InputError
from planner.core.illumination import Illumination

_KEYS = {
    "incidence": ("incidence_angle", "incidenceangle"),
    "sub_solar": ("sub_solar_azimuth", "subsolarazimuth"),
    "north": ("north_azimuth", "northazimuth"),
}
NORTH_UP_AZIMUTH_DEG = 270.0  # north at 12 o'clock, clockwise from 3 o'clock


def _number(v: Any) -> float | None:
    if isinstance(v, dict) and "value" in v:
        v = v["value"]
    if isinstance(v, list) and v:
        v = v[0]
    if isinstance(v, str):
        v = v.split("<")[0].strip()
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _walk(node: Any, found: dict[str, float]) -> None:
    """Collect the first value of each keyword, depth first through the label's groups."""
    if isinstance(node, dict):
        for k, v in node.items():
            key = str(k).strip().lower()
            for what, names in _KEYS.items():
                if key in names and what not in found:
                    x = _number(v)
                    if x is not None:
                        found[what] = x
            if isinstance(v, dict | list):
                _walk(v, found)
    elif isinstance(node, list):
        for v in node:
            _walk(v, found)


def _json_domain(tags: dict[str, str]) -> Any:
    """A GDAL ``json:`` metadata domain: one JSON string, which rasterio splits at its first
    separator into a key and a value; join them back."""
    for sep in (":", "="):
        text = "".join(f"{k}{sep}{v}" for k, v in tags.items())
        try:
            return json.loads(text)
        except ValueError:
            continue
    return None


def label_values(ds: Any) -> dict[str, float]:
    """The label's illumination keywords of an open rasterio dataset (degrees), by role."""
    found: dict[str, float] = {}
    _walk(dict(ds.tags()), found)
    for ns in ds.tag_namespaces() or []:
        tags = ds.tags(ns=ns)
        _walk(_json_domain(tags) if ns.startswith("json:") else dict(tags), found)
    return found


def illumination_from_tags(ds: Any, name: str, map_projected: bool) -> Illumination | None:
    """The image's sun from its label, or None when the label gives no incidence angle."""
    v = label_values(ds)
    if "incidence" not in v:
        return None
    elevation = 90.0 - v["incidence"]
    if not 0.0 < elevation <= 90.0:
        raise InputError(f"{name}: label incidence angle {v['incidence']:g} deg puts the sun at "
                         f"or below the horizon; expected an image of a sunlit surface")
    azimuth = None
    if "sub_solar" in v:
        north = v.get("north", NORTH_UP_AZIMUTH_DEG if map_projected else None)
        if north is not None:
            azimuth = (v["sub_solar"] - north) % 360.0
    return Illumination(elevation, azimuth)
