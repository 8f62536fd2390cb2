"""Configuration spaces (exact Minkowski sums by distance transform) and LZ candidates."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from planner.candidates import classify, sample_band
from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.cspace import lander_cspace, rover_cspace


def _brute_disc(occ, mpp, reach_m):
    """Brute force: a cell is unsafe if any obstacle centre lies within reach_m."""
    rows, cols = np.nonzero(occ)
    rr, cc = np.mgrid[: occ.shape[0], : occ.shape[1]]
    out = np.zeros(occ.shape, bool)
    for r, c in zip(rows, cols, strict=True):
        out |= (np.hypot(rr - r, cc - c) * mpp) <= reach_m
    return out


def test_lander_cspace_equals_brute_force():
    rng = np.random.default_rng(3)
    occ = rng.random((80, 90)) < 0.004
    for mpp in (1.0, 2.0):
        got = lander_cspace(occ, mpp, diameter_m=20.0)
        want = _brute_disc(occ, mpp, 10.0 + mpp / 2)
        np.testing.assert_array_equal(got, want)


def test_lander_disc_of_viable_centre_is_obstacle_free():
    rng = np.random.default_rng(4)
    occ = rng.random((200, 200)) < 0.002
    bad = lander_cspace(occ, 1.0, 50.0)
    free_r, free_c = np.nonzero(~bad)
    edt = ndimage.distance_transform_edt(~occ)
    assert np.all(edt[free_r, free_c] > 25.0)


def test_rover_square_at_1m_and_half_metre():
    occ = np.zeros((21, 21), bool)
    occ[10, 10] = True
    # 1 m square rover on 1 m cells: touching a neighbour cell is not overlap
    assert rover_cspace(occ, 1.0, 1.0).sum() == 1
    # on 0.5 m cells the Minkowski sum of a 0.5 m cell and a 1 m square is 1.5 m: 3x3 cells
    assert rover_cspace(occ, 0.5, 1.0).sum() == 9
    # a 0.5 m margin grows it by one cell on each side at 0.5 m/px
    assert rover_cspace(occ, 0.5, 1.0, margin_m=0.5).sum() == 25
    # disc footprint: radius 1/sqrt2 m + half a cell, strict; brute force on 0.25 m cells
    disc = rover_cspace(occ, 0.25, 1.0, footprint="disc")
    rr, cc = np.mgrid[:21, :21]
    np.testing.assert_array_equal(disc, np.hypot(rr - 10, cc - 10) * 0.25 < 0.5**0.5 + 0.125)
    assert disc.sum() == 37
    with pytest.raises(InputError, match=r"rover footprint must be 'square' or 'disc', g"):
        rover_cspace(occ, 1.0, 1.0, footprint="hexagon")


def test_empty_map_is_all_free():
    occ = np.zeros((10, 10), bool)
    assert not lander_cspace(occ, 1.0).any()
    assert not rover_cspace(occ, 1.0).any()


def test_band_is_uniform_by_area_and_seeded():
    px = sample_band((500.0, 500.0), 250.0, 750.0, 1.0, n=20_000, seed=7)
    r = np.hypot(px[:, 0] - 500, px[:, 1] - 500)
    assert r.min() >= 250 and r.max() <= 750
    # uniform by area: the fraction inside radius 500 is (500^2-250^2)/(750^2-250^2) = 0.375
    assert abs(np.mean(r < 500) - 0.375) < 0.015
    np.testing.assert_array_equal(px, sample_band((500.0, 500.0), 250.0, 750.0, 1.0, 20_000, 7))
    assert not np.array_equal(px, sample_band((500.0, 500.0), 250.0, 750.0, 1.0, 20_000, 8))
    with pytest.raises(InputError, match=r"LZ band must satisfy 0 <= inner < outer radiu"):
        sample_band((0.0, 0.0), 700.0, 300.0, 1.0)


def test_classify_inside_and_free():
    occ = np.zeros((300, 300), bool)
    occ[150, 150] = True
    bad = lander_cspace(occ, 1.0, 50.0)
    px = np.array([[150.0, 150.0], [150.0, 200.0], [10.0, 150.0], [150.0, 290.0]])
    c = classify(px, bad, 1.0, 50.0)
    np.testing.assert_array_equal(c.viable, [False, True, False, False])
    np.testing.assert_array_equal(c.inside, [True, True, False, False])


def test_frame_round_trip():
    f = GridFrame((100, 200), 2.0)
    px = np.array([[0.0, 0.0], [199.0, 99.0], [37.5, 12.25]])
    np.testing.assert_allclose(f.m_to_px(f.px_to_m(px)), px)
    centre = f.px_to_m(np.array([99.5, 49.5]))
    np.testing.assert_allclose(centre, [0.0, 0.0])
    # north is up: a smaller row is a larger y
    assert f.px_to_m(np.array([0, 0]))[1] > f.px_to_m(np.array([0, 10]))[1]
