"""The scene's orbital DTM product: posts 2 m apart over the scene's extent, the truth smoothed
to its effective resolution, noise of the stated size from its own seed (the scene unchanged),
written beside the truth and read back onto the image grid by the planner's DEM reader."""

from __future__ import annotations

import json

import numpy as np
import pytest

from planner.orbital.dem import load_dem
from sim.scene import SceneParams, generate_scene, save_scene
from sim.scene.dtm import DTMParams, dtm_seed, orbital_dtm


@pytest.fixture(scope="module")
def scene():
    return generate_scene(SceneParams(extent_m=384.0, seed=5))


def test_posts_extent_and_determinism(scene):
    d = orbital_dtm(scene)
    assert d.frame.mpp == 2.0 and d.frame.shape == (192, 192)
    assert d.frame.extent_m == scene.frame.extent_m
    again = orbital_dtm(generate_scene(SceneParams(extent_m=384.0, seed=5)))
    np.testing.assert_array_equal(d.elevation_m, again.elevation_m)
    assert d.seed == dtm_seed(5) != dtm_seed(6)
    on = d.on_grid(scene.frame)
    assert on.shape == scene.frame.shape and on.dtype == np.float32


def test_noise_of_the_stated_size_and_the_truth_untouched(scene):
    before = scene.elevation_m.copy()
    noisy = orbital_dtm(scene, DTMParams(vertical_sigma_m=0.25))
    clean = orbital_dtm(scene, DTMParams(vertical_sigma_m=0.0))
    np.testing.assert_array_equal(scene.elevation_m, before)
    diff = noisy.elevation_m - clean.elevation_m
    assert float(diff.std()) == pytest.approx(0.25, rel=0.02)
    assert abs(float(diff.mean())) < 0.05
    # correlated over the matching window, not white: neighbouring posts agree
    r = np.corrcoef(diff[:, :-1].ravel(), diff[:, 1:].ravel())[0, 1]
    assert r > 0.5


def test_relief_narrower_than_the_resolution_is_smeared(scene):
    clean = orbital_dtm(scene, DTMParams(vertical_sigma_m=0.0))
    # A 2 m spike of 10 m on a flat scene: its peak is spread over the effective resolution.
    flat = generate_scene(SceneParams(extent_m=384.0, seed=5))
    flat.elevation_m[:] = 0.0
    flat.rocks = flat.rocks[:0]
    flat._rock_layer = None
    flat.elevation_m[190:192, 190:192] = 10.0
    spike = orbital_dtm(flat, DTMParams(vertical_sigma_m=0.0)).elevation_m
    assert spike.max() < 2.0  # a 2 m x 2 m spike averaged over ~6 m
    half = spike > spike.max() / 2
    width_m = 2.0 * np.sqrt(half.sum() / np.pi) * 2.0
    assert 4.0 < width_m < 9.0  # full width at half maximum ~ the 6 m effective resolution
    assert clean.elevation_m.std() > 0


def test_written_beside_the_truth_and_read_onto_the_image_grid(scene, tmp_path):
    paths = save_scene(scene, tmp_path)
    assert {"dtm.tif", "dtm.json"} <= set(paths)
    z, mpp = load_dem(tmp_path / "dtm.tif", scene.frame.shape, scene.frame.mpp)
    assert mpp == scene.frame.mpp
    np.testing.assert_allclose(z, orbital_dtm(scene).on_grid(scene.frame), atol=1e-5)
    meta = json.loads((tmp_path / "dtm.json").read_text())
    assert meta["post_m"] == 2.0 and meta["params"]["vertical_sigma_m"] == 0.25
    assert any("Henriksen" in s for s in meta["sources"])
