"""GIS products read back by real readers (rasterio, pyogrio): GeoTIFFs on the image's
transform and CRS, hazard polygons over their pixels, the route from the LZ, plan.json's map
section, and the built-in scene as a Moon ISIS3 cube planned on like the GeoTIFF."""

from __future__ import annotations

import json

import numpy as np
import pytest
import rasterio
from gis_helpers import MOON_EQC, MOON_R_M, ORIGIN_XY_M, read_layer, write_raster
from rasterio.crs import CRS
from rasterio.features import rasterize
from rasterio.transform import from_origin

from planner.config import BandConfig, LanderConfig, MissionConfig, SAConfig
from planner.core.raster import load_image
from planner.mission import plan_mission
from planner.plan_io import save_plan
from planner.products import GEOTIFFS, LAYERS, map_coordinates, to_lonlat, write_products
from sim.scene import SceneParams, generate_scene, render_orbital

MPP = 1.0


@pytest.fixture(scope="module")
def moon(tmp_path_factory):
    """The built-in scene (512 m) as a Moon GeoTIFF and a Moon ISIS3 cube, and plans on both."""
    d = tmp_path_factory.mktemp("moon")
    image = render_orbital(generate_scene(SceneParams(extent_m=512.0, mpp=MPP)))
    t = from_origin(*ORIGIN_XY_M, MPP, MPP)
    tif = write_raster(d / "site.tif", image, t)
    cub = write_raster(d / "site.cub", image, t, driver="ISIS3")
    cfg = MissionConfig(requirement_m=150.0, optimizer="sa", lander=LanderConfig(10.0),
                        band=BandConfig(60.0, 200.0, 400), sa=SAConfig(iterations=20))
    imgs = {k: load_image(p) for k, p in (("tif", tif), ("cub", cub))}
    plans = {k: plan_mission(v.pixels, v.mpp, cfg, seed=3, sun_elevation_deg=30.0)
             for k, v in imgs.items()}
    return d, image, imgs, plans


def test_cube_and_geotiff_read_alike_and_plan_alike(moon):
    _, image, imgs, plans = moon
    tif, cub = imgs["tif"], imgs["cub"]
    assert cub.mpp_from == "isis3" and tif.mpp_from == "geotiff"
    np.testing.assert_array_equal(cub.pixels, image)
    np.testing.assert_array_equal(tif.pixels, image)
    assert cub.mpp == tif.mpp == MPP
    np.testing.assert_allclose(cub.georef.transform, tif.georef.transform)
    assert CRS.from_wkt(cub.georef.crs_wkt) == CRS.from_wkt(tif.georef.crs_wkt)
    a, b = plans["tif"].best, plans["cub"].best
    assert a.start_rc == b.start_rc and a.goal_rc == b.goal_rc
    np.testing.assert_array_equal(a.polyline_rc, b.polyline_rc)
    assert a.polyline_length_m == b.polyline_length_m


@pytest.fixture(scope="module")
def products(moon):
    d, _, imgs, plans = moon
    plan, georef = plans["cub"], imgs["cub"].georef
    track = plan.waypoints_m + np.array([0.3, -0.2])  # a drive beside the route
    out = d / "products"
    paths = write_products(out, plan, georef, track_xy_m=track)
    return out, paths, plan, georef, track


def test_geotiffs_on_the_image_grid(products, moon):
    out, paths, plan, _, _ = products
    masks = {"hazard_mask": plan.hazards.occupancy, "rover_cspace": plan.rover_obstacle,
             "lander_cspace": plan.lander_obstacle}
    with rasterio.open(moon[0] / "site.cub") as src:
        want_t, want_crs = src.transform, src.crs
    for name, (fn, _) in GEOTIFFS.items():
        assert paths[name] == out / fn
        with rasterio.open(out / fn) as ds:
            assert ds.driver == "GTiff" and ds.crs == want_crs
            assert ds.transform.almost_equals(want_t)
            np.testing.assert_array_equal(ds.read(1) == 255, masks[name])
    assert plan.hazards.occupancy.any() and not plan.hazards.occupancy.all()


def test_hazard_polygons_overlie_their_pixels(products, moon):
    out, _, plan, _, _ = products
    meta, polys, fields = read_layer(out / "plan.gpkg", "hazards")
    assert CRS.from_user_input(meta["crs"]) == CRS.from_string(MOON_EQC)
    assert meta["geometry_type"] == "Polygon" and len(polys) > 10
    with rasterio.open(moon[0] / "site.cub") as src:
        t, shape = src.transform, src.shape
    geoms = [{"type": "Polygon", "coordinates": [r.tolist() for r in rings]} for rings in polys]
    # GDAL burns the cells whose centres lie inside: exactly the hazard mask of the image.
    burnt = rasterize([(g, 1) for g in geoms], out_shape=shape, transform=t, dtype="uint8")
    np.testing.assert_array_equal(burnt.astype(bool), plan.hazards.occupancy)
    # One polygon, alone, covers exactly the pixels of its connected component.
    import cv2

    _, labels = cv2.connectedComponents(plan.hazards.occupancy.astype(np.uint8), connectivity=8)
    k = int(np.argmax([len(r[0]) for r in polys]))
    one = rasterize([(geoms[k], 1)], out_shape=shape, transform=t, dtype="uint8").astype(bool)
    np.testing.assert_array_equal(one, labels == fields["component"][k])
    np.testing.assert_array_equal(fields["cells"], [(labels == c).sum()
                                                    for c in fields["component"]])
    np.testing.assert_allclose(fields["area_map_units2"], fields["cells"] * MPP**2)
    region_kinds = {str(r.kind) for r in plan.hazards.regions}
    named = [set(k.split(",")) for k in fields["kinds"] if k != "mask"]
    assert named and all(k <= region_kinds for k in named)


def test_route_goal_candidates_track_layers(products):
    out, _, plan, georef, track = products
    import pyogrio

    assert sorted(n for n, _ in pyogrio.list_layers(out / "plan.gpkg")) == sorted(LAYERS)
    lz_xy = georef.px_to_map(np.array(plan.best.start_rc[::-1], float))
    goal_xy = georef.px_to_map(np.array(plan.best.goal_rc[::-1], float))
    _, (route,), f = read_layer(out / "plan.gpkg", "route")
    np.testing.assert_allclose(route[0], lz_xy, atol=1e-6)
    np.testing.assert_allclose(route[-1], goal_xy, atol=1e-6)
    # The LZ in map coordinates from first principles: the cube's origin plus whole cells.
    r, c = plan.best.start_rc
    np.testing.assert_allclose(lz_xy, (ORIGIN_XY_M[0] + (c + 0.5) * MPP,
                                       ORIGIN_XY_M[1] - (r + 0.5) * MPP))
    seg = np.hypot(*np.diff(route, axis=0).T).sum()
    assert seg == pytest.approx(plan.best.polyline_length_m, rel=1e-9)
    assert f["length_m"][0] == pytest.approx(plan.best.polyline_length_m)
    _, pts, f = read_layer(out / "plan.gpkg", "goal")
    roles = list(f["role"])
    np.testing.assert_allclose(pts[roles.index("goal")], goal_xy)
    np.testing.assert_allclose(pts[roles.index("lz")], lz_xy)
    assert roles.count("rim_goal") == len(plan.rim_goals_rc)
    _, cands, f = read_layer(out / "plan.gpkg", "lz_candidates")
    assert len(cands) == len(plan.candidates.px)
    np.testing.assert_array_equal(f["viable"].astype(bool), plan.candidates.viable)
    np.testing.assert_allclose(cands[0], georef.px_to_map(plan.candidates.px[0]))
    _, (line,), _ = read_layer(out / "plan.gpkg", "track")
    np.testing.assert_allclose(line, georef.px_to_map(plan.frame.m_to_px(track)), atol=1e-6)
    np.testing.assert_allclose(line[0] - lz_xy, [0.3, -0.2], atol=1e-6)  # site metres = map m


def test_route_geojson_in_lon_lat(products):
    out, _, plan, georef, _ = products
    doc = json.loads((out / "route.geojson").read_text())
    coords = np.array(doc["features"][0]["geometry"]["coordinates"])
    route = georef.px_to_map(np.asarray(plan.best.polyline_rc, float)[:, ::-1])
    # Equirectangular on a sphere, centre longitude 0: lon = x / R, lat = y / R (radians).
    np.testing.assert_allclose(coords, np.degrees(route / MOON_R_M), atol=1e-9)
    assert 25.0 < coords[0, 0] < 26.0 and 44.5 < coords[0, 1] < 45.5
    assert "longitude" in doc["coordinates"]


def test_plan_json_map_section(products, moon, tmp_path):
    _, _, plan, georef, _ = products
    m = map_coordinates(plan, georef)
    lz = georef.px_to_map(np.array(plan.best.start_rc[::-1], float))
    np.testing.assert_allclose(m["lz"]["map_xy"], lz, atol=1e-3)
    np.testing.assert_allclose(m["lz"]["lon_lat_deg"], np.degrees(lz / MOON_R_M), atol=1e-8)
    assert m["crs_authority"] is not None or m["crs_wkt"].startswith("PROJCS")
    save_plan(plan, tmp_path, {"image": {"path": "site.cub"}}, georef=georef)
    doc = json.loads((tmp_path / "plan.json").read_text())
    assert doc["map"]["goal"] == json.loads(json.dumps(m["goal"]))
    # Without a georeference: site metres, no longitude or latitude.
    s = map_coordinates(plan)
    assert s["crs_wkt"] is None and s["lz"]["lon_lat_deg"] is None
    np.testing.assert_allclose(s["lz"]["map_xy"], plan.waypoints_m[0], atol=1e-3)
    assert to_lonlat(georef.__class__(georef.transform), lz[None]) is None


def test_products_without_georeference(moon, tmp_path):
    plan = moon[3]["tif"]
    write_products(tmp_path, plan)  # site metres, no CRS
    with rasterio.open(tmp_path / "hazard_mask.tif") as ds:
        assert ds.crs is None
        x, y = ds.xy(*plan.best.start_rc)  # the cell centre, in map units
    np.testing.assert_allclose((x, y), plan.waypoints_m[0], atol=1e-9)
    _, (route,), _ = read_layer(tmp_path / "plan.gpkg", "route")
    np.testing.assert_allclose(route, plan.waypoints_m, atol=1e-9)
    doc = json.loads((tmp_path / "route.geojson").read_text())
    assert "site metres" in doc["coordinates"]
