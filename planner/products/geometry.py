"""Vector geometry from the planner's rasters and lines: polygons of a mask traced with
``cv2.findContours`` (holes kept), and the well-known binary (WKB) GDAL's writers take."""

from __future__ import annotations

import struct

import cv2
import numpy as np

# WKB geometry type codes (ISO, 2-D)
WKB_POINT, WKB_LINESTRING, WKB_POLYGON = 1, 2, 3


def mask_polygons(mask: np.ndarray, labels: np.ndarray | None = None
                  ) -> tuple[list[list[np.ndarray]], np.ndarray]:
    """Polygons of the true cells of ``mask``: a list of polygons, each a list of closed rings
    (outer first, then holes) as ``(n, 2)`` pixel ``(col, row)`` arrays; and the 8-connected
    component label of each polygon (``(n,)`` int, ``labels`` or those of
    ``cv2.connectedComponents``).

    The mask is traced at twice its resolution, so a ring runs a quarter pixel outside the
    centres of its boundary cells: every cell of a region lies strictly inside its polygon
    (a one-cell hazard is a 0.5 px square, not a point), and a gap of one free cell between
    two hazards stays open.
    """
    m = np.ascontiguousarray(np.asarray(mask, dtype=bool)).astype(np.uint8)
    polys: list[list[np.ndarray]] = []
    if not m.any():
        return polys, np.zeros(0, np.int64)
    if labels is None:
        _, labels = cv2.connectedComponents(m, connectivity=8)
    up = cv2.resize(m, (m.shape[1] * 2, m.shape[0] * 2), interpolation=cv2.INTER_NEAREST)
    contours, hierarchy = cv2.findContours(up, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    hier = hierarchy[0]
    owners = []
    for i, c in enumerate(contours):
        if hier[i][3] != -1:  # a hole: added with its outer ring
            continue
        rings = [_ring(contours[i])]
        child = hier[i][2]
        while child != -1:
            rings.append(_ring(contours[child]))
            child = hier[child][0]
        polys.append(rings)
        x, y = c[0, 0]
        owners.append(labels[y // 2, x // 2])
    return polys, np.asarray(owners, np.int64)


def _ring(contour: np.ndarray) -> np.ndarray:
    """A contour of the doubled mask -> a closed ring in the original pixel frame; sub-pixel
    ``i`` of the doubled grid has its centre at ``(i + 0.5) / 2 - 0.5 = i / 2 - 0.25``."""
    pts = contour.reshape(-1, 2).astype(np.float64) / 2.0 - 0.25
    if len(pts) < 3:  # a one-cell sliver traced as a line: use its cells' bounding box
        (c0, r0), (c1, r1) = pts.min(axis=0), pts.max(axis=0)
        pts = np.array([[c0, r0], [c1, r0], [c1, r1], [c0, r1]])
    return np.vstack([pts, pts[:1]])


def wkb_point(xy: np.ndarray) -> bytes:
    return struct.pack("<BIdd", 1, WKB_POINT, float(xy[0]), float(xy[1]))


def _coords(xy: np.ndarray) -> bytes:
    a = np.ascontiguousarray(np.asarray(xy, dtype="<f8").reshape(-1, 2))
    return struct.pack("<I", len(a)) + a.tobytes()


def wkb_linestring(xy: np.ndarray) -> bytes:
    return struct.pack("<BI", 1, WKB_LINESTRING) + _coords(xy)


def wkb_polygon(rings: list[np.ndarray]) -> bytes:
    return struct.pack("<BII", 1, WKB_POLYGON, len(rings)) + b"".join(_coords(r) for r in rings)
