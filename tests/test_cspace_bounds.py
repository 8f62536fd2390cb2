"""Configuration spaces at their boundaries, against a brute force over obstacle centres: the
lander's disc touching an obstacle cell's edge, the rover's disc and square footprints with a
margin, the defaults and the refused footprints (mutation testing found these unchecked)."""

from __future__ import annotations

import numpy as np
import pytest

from planner.core.errors import InputError
from planner.cspace import lander_cspace, rover_cspace


def _one_obstacle(n: int = 15) -> np.ndarray:
    occ = np.zeros((n, n), bool)
    occ[n // 2, n // 2] = True
    return occ


def _centre_distances(occ: np.ndarray, mpp: float) -> np.ndarray:
    """Euclidean distance (m) from every cell centre to the nearest obstacle centre, brute."""
    rr, cc = np.mgrid[: occ.shape[0], : occ.shape[1]]
    obs = np.argwhere(occ)
    d = np.hypot(rr[..., None] - obs[:, 0], cc[..., None] - obs[:, 1]).min(axis=-1)
    return d * mpp


def test_the_lander_disc_touching_a_cell_edge_is_unsafe():
    # 3 m disc at 1 m/px: reach 1.5 + 0.5 = 2.0 m; a centre exactly 2 cells away has the disc's
    # rim on the obstacle cell's near edge: "at most" counts it
    occ = _one_obstacle()
    got = lander_cspace(occ, 1.0, 3.0)
    want = _centre_distances(occ, 1.0) <= 2.0
    np.testing.assert_array_equal(got, want)
    assert got[7, 9] and not got[7, 10]


def test_the_lander_default_is_the_papers_50_m_disc():
    occ = np.zeros((81, 81), bool)
    occ[40, 40] = True
    np.testing.assert_array_equal(lander_cspace(occ, 1.0), lander_cspace(occ, 1.0, 50.0))
    assert lander_cspace(occ, 1.0)[40, 40 + 25] and not lander_cspace(occ, 1.0)[40, 40 + 26]


@pytest.mark.parametrize("diameter", [0.0, -1.0])
def test_a_lander_of_no_size_is_refused(diameter):
    with pytest.raises(InputError, match="lander footprint diameter"):
        lander_cspace(_one_obstacle(), 1.0, diameter)


@pytest.mark.parametrize(("width", "margin"), [(0.0, 0.0), (0.0, 1.0), (1.0, -0.5)])
def test_a_rover_of_no_size_or_a_negative_margin_is_refused(width, margin):
    with pytest.raises(InputError, match="rover footprint width"):
        rover_cspace(_one_obstacle(), 1.0, width, margin)


@pytest.mark.parametrize("margin", [0.0, 0.5, 1.3])
def test_the_rover_disc_with_a_margin_equals_brute_force(margin):
    occ = _one_obstacle()
    occ[3, 4] = True
    width = float(np.sqrt(2.0)) / 2.0  # disc radius width/sqrt 2 = 0.5 m exactly
    radius = 0.5 + margin + 0.5
    got = rover_cspace(occ, 1.0, width, margin, footprint="disc")
    np.testing.assert_array_equal(got, _centre_distances(occ, 1.0) < radius)
    if margin == 0.0:  # radius 1.0: the neighbour at exactly 1 m is clear (strictly below)
        assert got[7, 7] and not got[7, 8]


@pytest.mark.parametrize(("width", "margin", "mpp"), [(1.0, 0.0, 1.0), (1.0, 0.5, 1.0),
                                                       (2.0, 0.25, 0.5)])
def test_the_rover_square_equals_brute_force(width, margin, mpp):
    occ = _one_obstacle(21)
    rr, cc = np.mgrid[:21, :21]
    cheb = np.maximum(abs(rr - 10), abs(cc - 10)) * mpp
    # the Minkowski sum of an obstacle cell and the padded square: side mpp + width + 2 margin
    want = cheb < (mpp + width) / 2.0 + margin - 1e-9
    np.testing.assert_array_equal(rover_cspace(occ, mpp, width, margin), want)


def test_the_defaults_are_the_papers_footprints():
    occ = _one_obstacle()
    np.testing.assert_array_equal(rover_cspace(occ, 1.0), rover_cspace(occ, 1.0, 1.0, 0.0))
    # a lander under 1 m is small but valid
    assert lander_cspace(occ, 1.0, 0.5).sum() == 1
