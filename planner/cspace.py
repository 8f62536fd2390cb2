"""Configuration spaces by exact dilation of the workspace occupancy grid ``W``.

The paper dilates ``W`` with the robot footprint (its Fig. 4): a cell is free in ``C`` when the
footprint centred on it touches no obstacle. Dilation by a large disc with an approximate kernel
(an ellipse of 51 x 51 pixels) is both slow and inexact; a distance transform gives the exact
Minkowski sum in one linear-time pass (Felzenszwalb-Huttenlocher, as OpenCV's precise mask).

Obstacle cells are squares of side ``mpp`` centred on their pixel centres.
"""

from __future__ import annotations

import cv2
import numpy as np

from planner.core.errors import InputError


def _distance_px(occupancy: np.ndarray, metric: int) -> np.ndarray:
    """Distance in pixels from every cell centre to the nearest occupied cell centre.

    A grid with no obstacle gets +inf everywhere.
    """
    occ = np.asarray(occupancy, dtype=bool)
    if occ.ndim != 2:
        raise InputError(f"occupancy grid must be 2-D, got shape {occ.shape}")
    if not occ.any():
        return np.full(occ.shape, np.inf, dtype=np.float32)
    free = np.where(occ, 0, 255).astype(np.uint8)
    mask = cv2.DIST_MASK_PRECISE if metric == cv2.DIST_L2 else 3
    return cv2.distanceTransform(free, metric, mask)


def clearance_m(occupancy: np.ndarray, mpp: float) -> np.ndarray:
    """Euclidean distance in metres from each cell centre to the nearest obstacle cell centre."""
    return _distance_px(occupancy, cv2.DIST_L2) * np.float32(mpp)


def lander_cspace(occupancy: np.ndarray, mpp: float, diameter_m: float = 50.0) -> np.ndarray:
    """Obstacle mask of the lander's configuration space (True = a lander centred here is unsafe).

    The lander footprint is a disc of ``diameter_m``. It is unsafe where it would overlap an
    obstacle cell: where the distance to the nearest obstacle centre is at most
    ``diameter_m / 2 + mpp / 2`` (the half cell makes an obstacle cell count when its near edge,
    not only its centre, lies under the disc along the grid axes).
    """
    if diameter_m <= 0:
        raise InputError(f"lander footprint diameter must be > 0 m, got {diameter_m}")
    reach_m = diameter_m / 2.0 + mpp / 2.0
    return clearance_m(occupancy, mpp) <= reach_m


def rover_cspace(occupancy: np.ndarray, mpp: float, width_m: float = 1.0,
                 margin_m: float = 0.0, footprint: str = "square") -> np.ndarray:
    """Obstacle mask of the rover's configuration space (True = the rover centred here collides).

    ``footprint="square"`` is the paper's axis-aligned ``width_m`` square: the Minkowski sum of
    an obstacle cell (side ``mpp``) and the square is a square of side ``mpp + width_m``, so a
    cell collides when its Chebyshev distance to an obstacle centre is below half that.
    ``footprint="disc"`` uses the disc that holds the square in any heading (radius
    ``width_m / sqrt 2``), for a rover that turns in place. ``margin_m`` pads the footprint on
    every side for map error.
    """
    if width_m <= 0 or margin_m < 0:
        raise InputError(f"rover footprint width must be > 0 m and margin >= 0 m, got "
                         f"{width_m}, {margin_m}")
    occ = np.asarray(occupancy, dtype=bool)
    if footprint == "square":
        half_m = (mpp + width_m) / 2.0 + margin_m
        # Chebyshev distances are whole cells. The test runs in float32 (the transform's type),
        # where contact (d * mpp = half_m) rounds alike on both sides and stays free; a 1e-9 m
        # slack here was below float32 resolution (no cell changed over 119,310 footprints).
        return _distance_px(occ, cv2.DIST_C) * mpp < half_m
    if footprint == "disc":
        radius_m = width_m / np.sqrt(2.0) + margin_m + mpp / 2.0
        return clearance_m(occ, mpp) < radius_m
    raise InputError(f"rover footprint must be 'square' or 'disc', got {footprint!r}")
