"""Size-frequency distributions: closed forms, expected counts, and sampled counts per size bin
against the expectation within a Poisson tolerance (4 sigma + 2)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from planner.core.errors import InputError
from sim.scene.sfd import GolombekRappRocks, TraskEquilibrium, VIPEREnvSpec, crater_sfd


def _assert_bins_follow(sfd, diameters, area_m2, edges):
    counts, _ = np.histogram(diameters, bins=edges)
    for lo, hi, got in zip(edges[:-1], edges[1:], counts, strict=True):
        want = sfd.expected_count(area_m2, lo, hi)
        assert abs(got - want) <= 4.0 * np.sqrt(want) + 2.0, (lo, hi, got, want)


def test_trask_closed_form():
    t = TraskEquilibrium()
    assert t.cumulative(1.0) == pytest.approx(10 ** -1.1)
    assert t.cumulative(10.0) == pytest.approx(10 ** -3.1)
    # ~0.02 craters >= 2 m per m^2, as the brief says.
    assert t.cumulative(2.0) == pytest.approx(0.0199, rel=0.01)
    assert t.expected_count(1e6, 2.0, 300.0) == pytest.approx(
        1e6 * 10 ** -1.1 * (2.0 ** -2 - 300.0 ** -2))


def test_trask_samples_follow_distribution():
    t = TraskEquilibrium()
    area = 1.0e6
    d = t.sample(np.random.default_rng(1), area, 2.0, 300.0)
    assert d.min() >= 2.0 and d.max() <= 300.0
    _assert_bins_follow(t, d, area, [2, 3, 4, 6, 8, 16, 32, 64, 300])


def test_viper_spec_pieces_and_samples():
    v = VIPEREnvSpec()
    assert v.cumulative(10.0) == pytest.approx(29174 * 10 ** -1.92 * 1e-6)
    assert v.cumulative(100.0) == pytest.approx(156228 * 100 ** -2.389 * 1e-6)
    area = 4.0e6
    d = v.sample(np.random.default_rng(2), area, 2.0, 200.0)
    _assert_bins_follow(v, d, area, [2, 4, 8, 16, 40, 79, 81, 200])


def test_golombek_rapp_number_density_integrates_to_cumulative():
    g = GolombekRappRocks(0.04)
    assert g.q == pytest.approx(1.79 + 0.152 / 0.04)
    assert g.area_fraction(0.0) == pytest.approx(0.04)

    def n(d):
        return (4 / np.pi) * g.k * g.q * np.exp(-g.q * d) / d**2

    for d0 in (0.3, 0.7, 1.5):
        num, _ = quad(n, d0, 50.0, limit=200)
        assert g.cumulative(d0) == pytest.approx(num, rel=1e-6)


def test_golombek_rapp_samples_cover_the_model_area():
    g = GolombekRappRocks(0.05)
    area = 2.0e5
    d = g.sample(np.random.default_rng(3), area, 0.3, 10.0)
    _assert_bins_follow(g, d, area, [0.3, 0.4, 0.6, 1.0, 2.0, 10.0])
    # Rock area per unit area = F(0.3) - F(10), the definition of the model.
    covered = np.sum(np.pi * d**2 / 4) / area
    assert covered == pytest.approx(g.area_fraction(0.3) - g.area_fraction(10.0), rel=0.08)


def test_bad_inputs():
    with pytest.raises(InputError, match=r"SFD diameter range must satisfy 0 < d_min < d"):
        TraskEquilibrium().sample(np.random.default_rng(0), 1.0, 5.0, 2.0)
    with pytest.raises(InputError,
                       match=r"rock abundance k must be in \(0, 1\), got 0\.0"):
        GolombekRappRocks(0.0)
    with pytest.raises(InputError, match=r"crater SFD must be one of \['trask', 'viper'\],"):
        crater_sfd("nope")
