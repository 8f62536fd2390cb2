"""The commands on a NAC-like product: the built-in scene as a Moon ISIS3 cube with a 2 m DTM
of its truth beside it; run writes the GIS products in the cube's CRS, hazards writes its own,
and a DTM of another place is one error line and exit 2."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
import rasterio
from gis_helpers import MOON_EQC, MOON_R_M, ORIGIN_XY_M, read_layer, write_raster
from rasterio.transform import from_origin

from sim.cli import main as cli
from sim.scene import SceneParams, generate_scene, render_orbital

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    d = tmp_path_factory.mktemp("nac")
    scene = generate_scene(SceneParams(seed=2, extent_m=640.0, mpp=1.0))
    image = render_orbital(scene, sun_elevation_deg=40.0)
    cube = write_raster(d / "site.cub", image, from_origin(*ORIGIN_XY_M, 1.0, 1.0),
                        driver="ISIS3")
    z = scene.elevation_m
    dtm = cv2.resize(z, (z.shape[1] // 2, z.shape[0] // 2), interpolation=cv2.INTER_AREA)
    dem = write_raster(d / "dtm.tif", dtm.astype(np.float32),
                       from_origin(*ORIGIN_XY_M, 2.0, 2.0), nodata=-3.4028226550889045e38)
    far = write_raster(d / "far.tif", dtm.astype(np.float32),
                       from_origin(ORIGIN_XY_M[0] + 10_000.0, ORIGIN_XY_M[1], 2.0, 2.0))
    cfg = d / "small.toml"
    cfg.write_text("requirement_m = 120.0\nlength_margin_m = 5.0\n"
                   "[band]\ninner_m = 80.0\nouter_m = 180.0\ncandidates = 2000\n")
    return d, cube, dem, far, cfg


def test_run_on_cube_and_dtm_writes_gis_products(site, capsys):
    d, cube, dem, _, cfg = site
    out = d / "run"
    code = cli(["run", str(cube), "--config", str(cfg), "--sun-elevation", "40",
                "--dem", str(dem), "--hidden-rocks", "1", "--no-replay", "--out", str(out)])
    stdout = capsys.readouterr().out
    rep = json.loads((out / "report.json").read_text())
    assert code == (0 if rep["passed"] else 1)
    assert rep["terrain_source"] == (f"dem: {dem} (320 x 320 at 2 m/px resampled onto the "
                                     f"image's 640 x 640 at 1 m/px)")
    assert f"terrain: {rep['terrain_source']}" in stdout
    doc = json.loads((out / "plan.json").read_text())
    assert doc["provenance"]["image"]["mpp_from"] == "isis3"
    lz = np.array(doc["map"]["lz"]["map_xy"])
    np.testing.assert_allclose(doc["map"]["lz"]["lon_lat_deg"], np.degrees(lz / MOON_R_M),
                               atol=1e-8)
    with rasterio.open(cube) as src, rasterio.open(out / "rover_cspace.tif") as ds:
        assert ds.crs == src.crs and ds.transform.almost_equals(src.transform)
    _, (route,), _ = read_layer(out / "plan.gpkg", "route")
    np.testing.assert_allclose(route[0], lz, atol=1e-3)
    meta, (track,), _ = read_layer(out / "plan.gpkg", "track")
    assert len(track) > 10 and np.hypot(*(track[0] - lz)) < 2.0  # the drive starts at the LZ
    assert rasterio.crs.CRS.from_user_input(meta["crs"]) == rasterio.crs.CRS.from_string(MOON_EQC)
    gj = json.loads((out / "route.geojson").read_text())
    assert np.allclose(gj["features"][0]["geometry"]["coordinates"][0],
                       np.degrees(lz / MOON_R_M), atol=1e-8)


def test_dtm_elsewhere_is_exit_2(site, capsys):
    d, cube, _, far, cfg = site
    code = cli(["run", str(cube), "--config", str(cfg), "--sun-elevation", "40",
                "--dem", str(far), "--no-replay", "--out", str(d / "far")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "does not overlap the image's" in err[0]


def test_hazards_on_cube(site, capsys):
    d, cube, _, _, _ = site
    out = d / "hz"
    assert cli(["hazards", str(cube), "--out", str(out)]) == 0
    with rasterio.open(out / "hazard_mask.tif") as ds, rasterio.open(cube) as src:
        assert ds.crs == src.crs and ds.transform.almost_equals(src.transform)
        mask = ds.read(1) == 255
    _, polys, _ = read_layer(out / "hazards.gpkg", "hazards")
    assert len(polys) > 0 and mask.any()
    gj = json.loads((out / "hazards.geojson").read_text())
    assert len(gj["features"]) > 0
