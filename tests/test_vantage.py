"""Vantages: the viewshed is the line-of-sight definition itself, checked cell by cell against
an independent brute-force march on small DTMs; on a flat plain with a box pit it sees the floor
exactly from where the sight line over the near edge reaches it; the view grows with the mast;
candidates keep their stand-off and stand on passable ground."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from planner.vantage import (
    area_weights,
    band_cells,
    line_of_sight,
    pit_edge,
    score_vantages,
    viewshed,
)


def brute_force_visible(z: np.ndarray, eye_rc, eye_h: float, target_rc) -> tuple[bool, float]:
    """(visible, margin): the terrain sampled (bilinear, scipy) every half cell or less along
    the segment from the eye to the target ground, excluding the last half cell; ``margin``
    is the smallest clearance of the sight line over those samples (negative: blocked)."""
    (er, ec), (tr, tc) = eye_rc, target_rc
    ez = float(z[er, ec]) + eye_h
    tz = float(z[tr, tc])
    length = math.hypot(tr - er, tc - ec)
    n = math.ceil(2.0 * length)
    if n <= 1:
        return True, math.inf
    f = np.arange(1, n) / n
    rr, cc = er + f * (tr - er), ec + f * (tc - ec)
    ground = ndimage.map_coordinates(z.astype(np.float64), [rr, cc], order=1, mode="nearest")
    line = ez + f * (tz - ez)
    margin = float(np.min(line - ground))
    return margin > 0.0, margin


@pytest.mark.parametrize("seed", range(6))
def test_viewshed_equals_brute_force_line_of_sight(seed):
    rng = np.random.default_rng(seed)
    size = 28
    z = ndimage.gaussian_filter(rng.normal(0.0, 3.0, (size, size)), 1.5)
    rr, cc = np.indices(z.shape)
    z -= 6.0 * (np.hypot(rr - 14, cc - 16) < 6)  # a pit to look into
    eye = (int(rng.integers(2, size - 2)), int(rng.integers(2, size - 2)))
    h = float(rng.uniform(0.3, 2.0))
    region = np.ones(z.shape, bool)
    seen = viewshed(z, eye, h, region)
    disagree, hidden = 0, 0
    for t in np.argwhere(region):
        vis, margin = brute_force_visible(z, eye, h, tuple(t))
        hidden += not vis
        if vis != seen[t[0], t[1]] and abs(margin) > 1e-9:  # only rounding ties may differ
            disagree += 1
        assert line_of_sight(z, eye, h, tuple(t)) == seen[t[0], t[1]]
    assert disagree == 0
    assert 0 < hidden < region.sum()  # a rough DTM: some cells hidden, some seen


def test_box_pit_floor_is_seen_from_where_the_sight_line_over_the_edge_lands():
    # Flat plain at 0, a pit 20 m deep from column 40 on; an eye 1 m up, 5 cells back.
    z = np.zeros((9, 200))
    z[:, 40:] = -20.0
    seen = viewshed(z, (4, 35), 1.0, np.ones(z.shape, bool))
    # Bilinear between cell centres, the edge's top is column 39 (z 0): the sight line from
    # the eye over it drops 1 m per 4 cells, so it meets the floor (-20 m) at column
    # 35 + 4 * 21 = 119 (a touch blocks) and the floor is seen from column 120 on.
    floor_row = seen[4, 41:]
    first = 41 + int(np.argmax(floor_row))
    assert first == 120
    assert not floor_row[: first - 41].any() and floor_row[first - 41:].all()
    assert seen[4, 36:40].all()  # the plain before the edge


def test_view_grows_with_the_mast_and_weighs_walls_by_their_area():
    z = np.zeros((80, 80))
    rr, cc = np.indices(z.shape)
    r = np.hypot(rr - 40, cc - 40)
    z[r < 20] = -15.0
    z = ndimage.gaussian_filter(z, 1.0)  # walls a few cells wide
    pit = r < 20
    edge = pit_edge(pit, None)
    cells = np.array([[40, 63], [40, 65], [18, 40]])
    d = np.array([3.0, 5.0, 2.0])
    low = score_vantages(z, 1.0, edge, cells, d, 0.5, 0.0).view
    high = score_vantages(z, 1.0, edge, cells, d, 3.0, 0.0).view
    assert np.all(high >= low) and np.all(high > low + 1e-3)
    assert np.all((low >= 0) & (high <= 1.0)) and low.max() > 0
    w = area_weights(z, 1.0)
    assert w[40, 40] == pytest.approx(1.0) and w[pit & (r > 17)].max() > 3.0


def test_band_cells_keep_the_stand_off_and_stand_on_passable_ground():
    rr, cc = np.indices((120, 120))
    r = np.hypot(rr - 60, cc - 60)
    pit = r < 20
    standable = ~((cc > 60) & (rr < 60))  # a blocked quadrant
    cells, edge_m = band_cells(pit, standable, 1.0, 3.0, 10.0, 3.0)
    assert len(cells) > 20
    assert standable[cells[:, 0], cells[:, 1]].all()
    assert np.all((edge_m > 3.0) & (edge_m <= 13.0))
    d = ndimage.distance_transform_edt(~pit)
    np.testing.assert_allclose(edge_m, d[cells[:, 0], cells[:, 1]], atol=1e-3)


def test_the_scoring_kernel_is_line_of_sight_pair_by_pair():
    """The kernels skip stretches of a ray that clear the highest ground under them: the view
    must still be the weighted sum of ``line_of_sight`` (every sample tested) exactly, on a
    DTM large enough that many stretches are skipped and many are not."""
    from planner.vantage import _sees, _sees_bounded, block_max

    rng = np.random.default_rng(7)
    size = 150
    z = ndimage.gaussian_filter(rng.normal(0.0, 4.0, (size, size)), 2.0)
    rr, cc = np.indices(z.shape)
    r = np.hypot(rr - 75, cc - 70)
    z -= 25.0 * ndimage.gaussian_filter((r < 30).astype(float), 1.5)
    edge = r < 32
    cells = np.array([[75, 110], [75, 106], [30, 70], [120, 95], [74, 28], [40, 40]])
    v = score_vantages(z, 1.0, edge, cells, np.zeros(len(cells)), 1.5, 0.0)
    zz = np.ascontiguousarray(z, np.float64)
    bm = block_max(zz)
    skipped_rays = 0
    for i, e in enumerate(cells):
        ez = zz[e[0], e[1]] + 1.5
        seen = np.array([line_of_sight(z, tuple(e), 1.5, tuple(t)) for t in v.targets_rc])
        assert v.view[i] == pytest.approx(float(np.sum(v.weights * seen)), abs=1e-12)
        for t, s in zip(v.targets_rc[::7], seen[::7], strict=True):
            assert _sees_bounded(zz, bm, e[0], e[1], ez, t[0], t[1]) == s
            assert _sees(zz, e[0], e[1], ez, t[0], t[1]) == s
            skipped_rays += s
    assert 0.02 < v.view.min() and v.view.max() < 0.95 and skipped_rays > 20
    # the block maxima bound every cell of their block
    assert np.all(np.repeat(np.repeat(bm, 8, 0), 8, 1)[:size, :size] >= zz)
