"""A goal worth driving to: vantages on the pit's rim and what a camera there sees of the pit.

The pit's *edge* is the pit found in the image together with the steep ground touching it on
the DTM (its walls, a collapse ramp): the rover keeps its stand-off from that. A *vantage* is a
cell where the rover can stand (free in its configuration space, passable in the costmap, so
within its slope and step limits) between ``standoff_m`` and ``standoff_m + search_m`` back
from the edge; candidates are taken every ``spacing_m`` (a grid of cells, so neighbours that
would see the same thing are not all scored).

Its *view* is the fraction of the pit's surface (the edge region's cells weighted by their
area on the DTM, ``sqrt(1 + |grad z|^2)`` per cell, so a wall counts for its height and not
only its footprint) in line of sight of a camera ``mast_height_m`` above the vantage's ground.

Line of sight (``line_of_sight``, the one definition): from the eye ``E`` (the vantage cell's
centre at ``z + mast``) to a target ``T`` (a cell centre on the ground), the terrain, bilinear
between cell centres, must stay strictly below the segment ``E T`` at every sample every half
cell along it (the samples at ``k / n`` of the way for ``k = 1 .. n - 1``, ``n = ceil(2 L)``
with ``L`` the length in cells, leaving out the last half cell at the target itself). The
scoring kernel evaluates it for many eyes and targets at once (numba, both cores), stops a
ray at its first blocked sample, from the eye's side, where the rim usually blocks, and skips
the stretches of a ray that clear the highest ground under them (``BLOCK``: the same answer).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numba as nb
import numpy as np
from scipy import ndimage

from planner.core.errors import InputError
from planner.cspace import clearance_m

# Targets per scoring pass: pits larger than this many cells are sampled on a regular grid.
MAX_TARGETS = 1000
# Largest surface-area factor of one cell (a wall steeper than ~85 deg counts as 85 deg).
MAX_AREA_FACTOR = 12.0


@nb.njit(cache=True)
def _bilinear(z, r, c):  # pragma: no cover - compiled
    rows, cols = z.shape
    r0 = min(max(math.floor(r), 0), rows - 2)
    c0 = min(max(math.floor(c), 0), cols - 2)
    fr = r - r0
    fc = c - c0
    top = z[r0, c0] * (1.0 - fc) + z[r0, c0 + 1] * fc
    bot = z[r0 + 1, c0] * (1.0 - fc) + z[r0 + 1, c0 + 1] * fc
    return top * (1.0 - fr) + bot * fr


@nb.njit(cache=True)
def _sees(z, er, ec, ez, tr, tc):  # pragma: no cover - compiled
    """True when the target cell (tr, tc) on the ground is in sight of the eye (er, ec, ez)."""
    dr = tr - er
    dc = tc - ec
    n = math.ceil(2.0 * math.sqrt(dr * dr + dc * dc))
    tz = z[tr, tc]
    for k in range(1, n):
        f = k / n
        if _bilinear(z, er + f * dr, ec + f * dc) >= ez + f * (tz - ez):
            return False
    return True


# The kernels test a ray's samples ``SEGMENT`` at a time against the highest cell of the
# ``BLOCK x BLOCK`` blocks under them: a bilinear sample never exceeds its four cells, so a
# segment whose sight line clears that height by ``CLEAR_M`` is clear at every sample and is
# not sampled; any other segment is sampled as ``_sees`` does. Same answer, sample for sample
# (the margin is far above the rounding of a bilinear mix), a fraction of the samples.
BLOCK = 8
SEGMENT = 24
CLEAR_M = 1e-6


def block_max(z: np.ndarray, block: int = BLOCK) -> np.ndarray:
    """The highest value of each ``block x block`` block of ``z`` (edge blocks partial)."""
    r, c = z.shape
    rb, cb = -(-r // block), -(-c // block)
    p = np.full((rb * block, cb * block), -np.inf)
    p[:r, :c] = z
    return p.reshape(rb, block, cb, block).max(axis=(1, 3))


@nb.njit(cache=True)
def _sees_bounded(z, bmax, er, ec, ez, tr, tc):  # pragma: no cover - compiled
    """``_sees`` with whole segments cleared by the block maxima ``bmax`` (see ``BLOCK``)."""
    rows, cols = z.shape
    dr = tr - er
    dc = tc - ec
    n = math.ceil(2.0 * math.sqrt(dr * dr + dc * dc))
    tz = z[tr, tc]
    k = 1
    while k < n:
        k1 = min(k + SEGMENT, n)
        f0 = k / n
        f1 = (k1 - 1) / n
        ra = er + f0 * dr
        rb = er + f1 * dr
        ca = ec + f0 * dc
        cb = ec + f1 * dc
        # the cells whose values the segment's bilinear samples mix (as _bilinear clamps)
        rlo = min(max(math.floor(min(ra, rb)), 0), rows - 2)
        rhi = min(max(math.floor(max(ra, rb)), 0), rows - 2) + 1
        clo = min(max(math.floor(min(ca, cb)), 0), cols - 2)
        chi = min(max(math.floor(max(ca, cb)), 0), cols - 2) + 1
        top = -np.inf
        for bi in range(rlo // BLOCK, rhi // BLOCK + 1):
            for bj in range(clo // BLOCK, chi // BLOCK + 1):
                top = max(top, bmax[bi, bj])
        if top < min(ez + f0 * (tz - ez), ez + f1 * (tz - ez)) - CLEAR_M:
            k = k1
            continue
        for kk in range(k, k1):
            f = kk / n
            if _bilinear(z, er + f * dr, ec + f * dc) >= ez + f * (tz - ez):
                return False
        k = k1
    return True


@nb.njit(cache=True, parallel=True)
def _view_kernel(z, bmax, eyes, eye_z, targets, weights):  # pragma: no cover - compiled
    k = eyes.shape[0]
    out = np.zeros(k, dtype=np.float64)
    for i in nb.prange(k):
        er = eyes[i, 0]
        ec = eyes[i, 1]
        seen = 0.0
        for j in range(targets.shape[0]):
            if _sees_bounded(z, bmax, er, ec, eye_z[i], targets[j, 0], targets[j, 1]):
                seen += weights[j]
        out[i] = seen
    return out


@nb.njit(cache=True, parallel=True)
def _viewshed_kernel(z, bmax, er, ec, ez, cells):  # pragma: no cover - compiled
    out = np.zeros(cells.shape[0], dtype=np.bool_)
    for j in nb.prange(cells.shape[0]):
        out[j] = _sees_bounded(z, bmax, er, ec, ez, cells[j, 0], cells[j, 1])
    return out


def line_of_sight(z: np.ndarray, eye_rc: tuple[int, int], eye_height_m: float,
                  target_rc: tuple[int, int]) -> bool:
    """True when the ground cell ``target_rc`` is in sight of an eye ``eye_height_m`` above
    the ground cell ``eye_rc`` on the elevation grid ``z`` (the module doc's definition)."""
    zz = np.ascontiguousarray(z, dtype=np.float64)
    er, ec = (int(v) for v in eye_rc)
    return bool(_sees(zz, er, ec, zz[er, ec] + float(eye_height_m), int(target_rc[0]),
                      int(target_rc[1])))


def viewshed(z: np.ndarray, eye_rc: tuple[int, int], eye_height_m: float,
             region: np.ndarray) -> np.ndarray:
    """Bool mask (``z``'s shape): the cells of ``region`` in sight of the eye."""
    zz = np.ascontiguousarray(z, dtype=np.float64)
    cells = np.argwhere(np.asarray(region, dtype=bool)).astype(np.int64)
    er, ec = (int(v) for v in eye_rc)
    out = np.zeros(zz.shape, dtype=bool)
    if len(cells):
        vis = _viewshed_kernel(zz, block_max(zz), er, ec, zz[er, ec] + float(eye_height_m),
                               cells)
        out[cells[vis, 0], cells[vis, 1]] = True
    return out


def area_weights(z: np.ndarray, mpp: float) -> np.ndarray:
    """Surface area of each cell relative to its footprint, ``sqrt(1 + |grad z|^2)`` (capped
    at ``MAX_AREA_FACTOR``)."""
    gr, gc = np.gradient(np.asarray(z, dtype=np.float64), mpp)
    return np.minimum(np.sqrt(1.0 + gr * gr + gc * gc), MAX_AREA_FACTOR)


def pit_edge(pit_mask: np.ndarray, wall: np.ndarray | None) -> np.ndarray:
    """The pit and the steep ground touching it (8-connected): what the rover keeps back
    from, and the surface a vantage should see."""
    pit = np.asarray(pit_mask, dtype=bool)
    if wall is None or not wall.any():
        return pit.copy()
    lab, _ = ndimage.label(wall | pit, structure=np.ones((3, 3), bool))
    touching = np.unique(lab[pit])
    return np.isin(lab, touching[touching > 0]) | pit


@dataclass(frozen=True)
class Vantages:
    """Scored vantage candidates: ``cells_rc`` (K, 2) int64, ``view`` (K,) fraction of the
    pit's surface in sight, ``edge_m`` (K,) distance back from the edge; ``targets_rc`` and
    ``weights`` the pit surface samples scored against; ``mast_height_m`` and ``min_view``."""

    cells_rc: np.ndarray
    view: np.ndarray
    edge_m: np.ndarray
    targets_rc: np.ndarray
    weights: np.ndarray
    mast_height_m: float
    min_view: float

    @property
    def ok(self) -> np.ndarray:
        return self.view >= self.min_view

    @property
    def goals_rc(self) -> np.ndarray:
        """The vantages good enough to be goals (view at least ``min_view``)."""
        return self.cells_rc[self.ok]

    def shifted(self, dr: int, dc: int) -> Vantages:
        """The same vantages with cells given on a grid whose origin is ``(-dr, -dc)`` here
        (from a window of the grid back to the grid)."""
        d = np.array([dr, dc], dtype=np.int64)
        return dataclasses.replace(self, cells_rc=self.cells_rc + d,
                                   targets_rc=self.targets_rc + d)

    def view_of(self, cell_rc: tuple[int, int]) -> float:
        """The view of a candidate cell (NaN if it is not one)."""
        hit = np.flatnonzero((self.cells_rc[:, 0] == cell_rc[0])
                             & (self.cells_rc[:, 1] == cell_rc[1]))
        return float(self.view[hit[0]]) if len(hit) else math.nan


def band_cells(edge: np.ndarray, standable: np.ndarray, mpp: float, standoff_m: float,
               search_m: float, spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
    """``(cells_rc, edge_m)``: standable cells ``standoff_m`` to ``standoff_m + search_m``
    back from ``edge`` on a grid ``spacing_m`` apart (plus the one-cell ring at the stand-off
    itself, so a thin band is never missed between grid lines)."""
    d = clearance_m(edge, mpp)
    band = standable & (d > standoff_m) & (d <= standoff_m + max(search_m, mpp))
    step = max(1, round(spacing_m / mpp))
    rows, cols = np.indices(edge.shape, sparse=True)
    lattice = (rows % step == 0) & (cols % step == 0)
    ring = (d > standoff_m) & (d <= standoff_m + mpp)
    cells = np.argwhere(band & (lattice | ring)).astype(np.int64)
    return cells, d[cells[:, 0], cells[:, 1]].astype(np.float64)


def score_vantages(z: np.ndarray, mpp: float, edge: np.ndarray, cells_rc: np.ndarray,
                   edge_m: np.ndarray, mast_height_m: float, min_view: float) -> Vantages:
    """The view of every candidate cell over the pit surface ``edge`` (module doc)."""
    zz = np.ascontiguousarray(z, dtype=np.float64)
    tgt = np.argwhere(edge).astype(np.int64)
    if len(tgt) == 0:
        raise InputError("vantages: the pit region is empty")
    w = area_weights(zz, mpp)[tgt[:, 0], tgt[:, 1]]
    if len(tgt) > MAX_TARGETS:  # a regular sub-grid of the pit keeps the fraction unbiased
        s = math.ceil(math.sqrt(len(tgt) / MAX_TARGETS))
        keep = (tgt[:, 0] % s == 0) & (tgt[:, 1] % s == 0)
        tgt, w = tgt[keep], w[keep]
    w = w / w.sum()
    cells = np.asarray(cells_rc, dtype=np.int64).reshape(-1, 2)
    eye_z = zz[cells[:, 0], cells[:, 1]] + float(mast_height_m) if len(cells) else np.zeros(0)
    view = _view_kernel(zz, block_max(zz), cells, eye_z, tgt, w) if len(cells) else np.zeros(0)
    return Vantages(cells, np.asarray(view, dtype=np.float64), np.asarray(edge_m, np.float64),
                    tgt, w, float(mast_height_m), float(min_view))
