"""Helpers of the GIS tests: a Moon map projection, rasters written by GDAL, and a reader of
the WKB geometries the GeoPackage holds (independent of the writer's code)."""

from __future__ import annotations

import struct

import numpy as np

MOON_EQC = "IAU_2015:30110"  # Moon 2015 sphere, equirectangular, centre longitude 0
MOON_R_M = 1_737_400.0
# Near the Lacus Mortis pit (44.96 N, 25.61 E): x = R lon, y = R lat on the equirectangular map.
ORIGIN_XY_M = (776_600.0, 1_363_600.0)


def write_raster(path, array, transform, crs=MOON_EQC, driver="GTiff", nodata=None):
    import rasterio
    from rasterio.crs import CRS

    a = np.asarray(array)
    with rasterio.open(path, "w", driver=driver, width=a.shape[1], height=a.shape[0], count=1,
                       dtype=a.dtype.name, crs=None if crs is None else CRS.from_string(crs),
                       transform=transform, nodata=nodata) as ds:
        ds.write(a, 1)
    return path


def _points(buf: bytes, off: int) -> tuple[np.ndarray, int]:
    (n,) = struct.unpack_from("<I", buf, off)
    pts = np.frombuffer(buf, "<f8", 2 * n, off + 4).reshape(n, 2)
    return pts, off + 4 + 16 * n


def read_wkb(buf: bytes):
    """Point -> (2,), LineString -> (n, 2), Polygon -> list of rings (little-endian 2-D)."""
    order, kind = struct.unpack_from("<BI", buf, 0)
    assert order == 1
    if kind == 1:
        return np.array(struct.unpack_from("<dd", buf, 5))
    if kind == 2:
        return _points(buf, 5)[0]
    assert kind == 3, kind
    (nrings,) = struct.unpack_from("<I", buf, 5)
    off, rings = 9, []
    for _ in range(nrings):
        ring, off = _points(buf, off)
        rings.append(ring)
    return rings


def read_layer(path, layer):
    import pyogrio.raw

    meta, _, geoms, fields = pyogrio.raw.read(str(path), layer=layer)
    return meta, [read_wkb(bytes(g)) for g in geoms], dict(zip(meta["fields"], fields,
                                                                strict=True))
