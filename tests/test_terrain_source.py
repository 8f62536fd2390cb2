"""Terrain for real images: a co-registered DEM (load_dem) or photoclinometry from the image,
validated against known relief (own Lambert renders and the synthetic scene's truth)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import tifffile

from planner.core.errors import InputError
from planner.orbital.dem import SCENE_TERRAIN, describe_source, load_dem
from planner.orbital.photoclinometry import integrate_sun_slope, photoclinometry, shading_table

# ---------------------------------------------------------------------------------------------
# helpers


def write_dem(path, z, mpp, nodata=None, scale=True):
    tags = []
    if scale:
        tags.append((33550, "d", 3, (mpp, mpp, 0.0), True))
    if nodata is not None:
        tags.append((42113, "s", 0, f"{nodata}", True))
    tifffile.imwrite(path, z, photometric="minisblack", extratags=tags)
    return path


def smooth_relief(shape, mpp, seed=0):
    """A smooth random surface [m] (a few metres of relief at ~30 m wavelengths)."""
    rng = np.random.default_rng(seed)
    z = rng.standard_normal(shape).astype(np.float32)
    z = cv2.GaussianBlur(z, (0, 0), 8.0 / mpp)
    return (z / z.std() * 3.0).astype(np.float32)


def up_sun_slope(z, mpp, az_deg, baseline_m=4.0):
    """dz/dt toward the sun of ``z`` smoothed on ``baseline_m``."""
    zs = cv2.GaussianBlur(np.asarray(z, np.float32), (0, 0), baseline_m / 2.0 / mpp)
    d_row, d_col = np.gradient(zs.astype(np.float64), mpp)
    a = np.radians(az_deg)
    return d_col * np.sin(a) - d_row * np.cos(a)  # east part + north part (north = -row)


def lambert_render(z, mpp, el_deg, az_deg):
    """Plain Lambert, nadir, uniform albedo, no cast shadows: flat ground at 100 DN."""
    e, a = np.radians(el_deg), np.radians(az_deg)
    sun = np.array([np.sin(a) * np.cos(e), np.cos(a) * np.cos(e), np.sin(e)])
    d_row, d_col = np.gradient(z.astype(np.float64), mpp)
    zx, zy = d_col, -d_row
    mu0 = (-zx * sun[0] - zy * sun[1] + sun[2]) / np.sqrt(1 + zx**2 + zy**2)
    return np.clip(np.rint(100.0 * np.clip(mu0, 0, None) / sun[2]), 0, 255).astype(np.uint8)


def corr(a, b, mask=None):
    if mask is not None:
        a, b = a[mask], b[mask]
    return float(np.corrcoef(np.ravel(a), np.ravel(b))[0, 1])


# ---------------------------------------------------------------------------------------------
# load_dem


def test_dem_same_grid_round_trip(tmp_path):
    z = smooth_relief((64, 80), 1.0) + 1500.0
    p = write_dem(tmp_path / "dem.tif", z, 1.0)
    out, mpp = load_dem(p, (64, 80), 1.005)  # within 1 %: same grid
    assert out.dtype == np.float32 and out.shape == (64, 80)
    assert mpp == 1.005
    np.testing.assert_array_equal(out, z)


@pytest.mark.parametrize("dtype", [np.float64, np.int16])
def test_dem_other_sample_types(tmp_path, dtype):
    z = (smooth_relief((32, 32), 2.0) * 100).astype(dtype)
    out, _ = load_dem(write_dem(tmp_path / "d.tif", z, 2.0), (32, 32), 2.0)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, z.astype(np.float32), rtol=1e-6)


@pytest.mark.parametrize("use_nan", [False, True])
def test_dem_nodata_filled_from_neighbours(tmp_path, use_nan):
    rows, cols = np.mgrid[:60, :60]
    z = (0.5 * cols + 0.2 * rows).astype(np.float32)  # a plane: a good fill stays near it
    holes = np.zeros_like(z, bool)
    holes[20:30, 25:40] = True
    holes[50:, :5] = True
    bad = z.copy()
    nodata = -3.4028226550889045e38  # the LROC DTM value
    bad[holes] = np.nan if use_nan else nodata
    p = write_dem(tmp_path / "h.tif", bad, 1.0, nodata=None if use_nan else nodata)
    out, _ = load_dem(p, (60, 60), 1.0)
    assert np.all(np.isfinite(out))
    np.testing.assert_array_equal(out[~holes], z[~holes])
    # Filled cells lie within the range of the valid ones and near the plane.
    assert out[holes].min() >= z.min() and out[holes].max() <= z.max()
    assert np.abs(out[holes] - z[holes]).max() < 6.0


def test_dem_refuses_too_many_holes(tmp_path):
    z = np.ones((50, 50), np.float32)
    z[:, :11] = -9999.0  # 22 %
    p = write_dem(tmp_path / "holes.tif", z, 1.0, nodata=-9999)
    with pytest.raises(InputError, match=r"22 % of the cells are no-data"):
        load_dem(p, (50, 50), 1.0)
    z[:, 10] = 1.0  # 20 %: accepted
    out, _ = load_dem(write_dem(tmp_path / "ok.tif", z, 1.0, nodata=-9999), (50, 50), 1.0)
    assert np.allclose(out, 1.0)


def test_dem_int16_nodata(tmp_path):
    z = np.full((40, 40), 120, np.int16)
    z[5:8, 5:8] = -32768
    out, _ = load_dem(write_dem(tmp_path / "i.tif", z, 1.0, nodata=-32768), (40, 40), 1.0)
    np.testing.assert_allclose(out, 120.0)


def test_dem_resampled_when_extent_matches(tmp_path):
    # A 2 m/px plane of 64 x 64 covers the 128 x 128 1 m/px image: resampled onto it.
    cc = np.arange(64)[None, :].repeat(64, 0)
    z = (3.0 * cc).astype(np.float32)  # 1.5 m per metre east
    out, mpp = load_dem(write_dem(tmp_path / "c.tif", z, 2.0), (128, 128), 1.0)
    assert out.shape == (128, 128) and mpp == 1.0
    # Pixel-centre alignment: image col c sits at DEM col (c + 0.5) / 2 - 0.5.
    cols = (np.arange(128) + 0.5) / 2 - 0.5
    want = 3.0 * np.clip(cols, 0, 63)
    np.testing.assert_allclose(out[64], want, atol=1e-3)
    # Finer DEM, shrunk (area mean: no aliasing of a 2 px checkerboard).
    fine = np.indices((256, 256)).sum(axis=0) % 2 * 10.0
    out, _ = load_dem(write_dem(tmp_path / "f.tif", fine.astype(np.float32), 0.5),
                      (128, 128), 1.0)
    np.testing.assert_allclose(out, 5.0, atol=1e-4)


def test_dem_not_covering_is_refused(tmp_path):
    p = write_dem(tmp_path / "small.tif", np.zeros((256, 256), np.float32), 2.0)
    with pytest.raises(InputError,
                       match=r"--dem .*small.tif: 256 x 256 at 2 m/px does not cover") as err:
        load_dem(p, (1024, 1024), 1.0)
    assert str(err.value) == (f"--dem {p}: 256 x 256 at 2 m/px does not cover the image's "
                              f"1024 x 1024 at 1 m/px; give a co-registered DEM")
    # Same shape, scale 2 % off: not the same grid, and not the same extent either.
    p = write_dem(tmp_path / "off.tif", np.zeros((100, 100), np.float32), 1.02)
    with pytest.raises(InputError, match="does not cover"):
        load_dem(p, (100, 100), 1.0)


def test_dem_bad_files(tmp_path):
    with pytest.raises(InputError, match=r"--dem .*nope.tif: no such file; expected a GeoTIFF"):
        load_dem(tmp_path / "nope.tif", (10, 10), 1.0)
    junk = tmp_path / "junk.tif"
    junk.write_text("not a tiff")
    with pytest.raises(InputError, match=r"junk.tif: not a readable TIFF"):
        load_dem(junk, (10, 10), 1.0)
    p = write_dem(tmp_path / "noscale.tif", np.zeros((10, 10), np.float32), 1.0, scale=False)
    with pytest.raises(InputError, match="no ModelPixelScaleTag"):
        load_dem(p, (10, 10), 1.0)
    p = write_dem(tmp_path / "u8.tif", np.zeros((10, 10), np.uint8), 1.0)
    with pytest.raises(InputError, match="sample type uint8 not supported"):
        load_dem(p, (10, 10), 1.0)
    p = write_dem(tmp_path / "rgb.tif", np.zeros((10, 10, 3), np.float32), 1.0)
    with pytest.raises(InputError, match="not a single-band raster"):
        load_dem(p, (10, 10), 1.0)
    with pytest.raises(InputError,
                       match=r"--dem .*junk.tif: not a readable TIFF") as err:
        load_dem(junk, (10, 10), 1.0)
    assert "\n" not in str(err.value)  # one line for the CLI


# ---------------------------------------------------------------------------------------------
# integration and shading


def test_shading_table_lambert_is_exact_and_monotonic():
    theta, ratio = shading_table(30.0, "lambert", 35.0)
    np.testing.assert_allclose(ratio, np.sin(np.radians(30) - theta) / 0.5, rtol=1e-12)
    assert np.all(np.diff(ratio) < 0)
    assert theta[0] == pytest.approx(np.radians(-35.0)) and theta[-1] < np.radians(30.0)
    theta, ratio = shading_table(30.0, "lunar-lambert")
    assert np.all(np.diff(ratio) < 0)
    assert ratio[np.argmin(np.abs(theta))] == pytest.approx(1.0, abs=1e-3)


def test_integrate_recovers_along_row_relief():
    rows, cols, mpp = 40, 300, 0.5
    t = np.arange(cols) * mpp
    z = 2.0 * np.cos(2 * np.pi * t / 37.0) + 0.5 * np.sin(2 * np.pi * t / 11.0)
    slope = (-2.0 * 2 * np.pi / 37.0 * np.sin(2 * np.pi * t / 37.0)
             + 0.5 * 2 * np.pi / 11.0 * np.cos(2 * np.pi * t / 11.0))
    got = integrate_sun_slope(np.tile(slope, (rows, 1)), mpp, cross_weight=0.1)
    err = (got - got.mean()) - (z - z.mean())[None, :]
    assert np.abs(err).max() < 0.02 * np.ptp(z)


@pytest.mark.parametrize("coarse_cells", [1000, 50])
def test_integrate_frees_unknown_steps(coarse_cells):
    # A 10 m deep pit-like trench (rows 40-60): the shadow reading rises 10 m toward +col;
    # the lit far wall is clipped to -0.7 (1.4 m of its 10 m drop). Used as data the wall
    # leaves the plain beyond the trench high and the trench shallow; freed (w = 0), the
    # neighbouring rows pull the plain level and the wall takes the drop.
    rows, cols, mpp = 100, 200, 1.0
    slope = np.zeros((rows, cols))
    slope[40:60, 80:120] = 0.25
    slope[40:60, 78:80] = -0.7
    weight = np.ones((rows, cols))
    weight[40:60, 78:80] = 0.0
    r = 50

    def step_and_depth(z):
        before, after, floor = z[r, :70].mean(), z[r, 150:].mean(), z[r, 80:84].mean()
        return after - before, before - floor

    step0, depth0 = step_and_depth(integrate_sun_slope(slope, mpp, cross_weight=0.03))
    step1, depth1 = step_and_depth(integrate_sun_slope(slope, mpp, weight=weight,
                                                       cross_weight=0.03,
                                                       coarse_cells=coarse_cells))
    assert step0 > 4.0 and depth0 < 2.5  # the bias being fixed
    assert step1 < 0.6 * step0
    assert depth1 > 2.5 * depth0
    # All known: the same as no weight at all.
    np.testing.assert_allclose(integrate_sun_slope(slope, mpp, weight=np.ones_like(slope)),
                               integrate_sun_slope(slope, mpp))


# ---------------------------------------------------------------------------------------------
# photoclinometry: self-consistency on our own Lambert renders


def hill_and_crater(n=256, mpp=1.0):
    rr, cc = np.mgrid[:n, :n].astype(np.float64)
    hill = 6.0 * np.exp(-((cc - 80) ** 2 + (rr - 90) ** 2) / (2 * 14.0**2))
    r = np.hypot(cc - 170, rr - 160) * mpp
    radius, depth = 30.0, 6.0  # d/D 0.1: walls ~22 deg, lit at sun el 45
    bowl = np.where(r < radius, depth * ((r / radius) ** 2 - 1), 0.0)
    rim = np.where(r >= radius, 1.0 * np.exp(-(r - radius) / 8.0), 1.0)
    return (hill + bowl + rim * (r < 60)).astype(np.float32), (90, 80), (160, 170)


@pytest.mark.parametrize("az", [125.0, 270.0])
def test_hill_and_crater_recovered(az):
    z, hill_rc, crater_rc = hill_and_crater()
    img = lambert_render(z, 1.0, 45.0, az)
    h = photoclinometry(img, 1.0, 45.0, az, photometry="lambert")
    assert h.shape == z.shape and h.dtype == np.float32
    rr, cc = np.mgrid[:256, :256]

    def at(a, rc, rad):
        return a[np.hypot(rr - rc[0], cc - rc[1]) < rad]

    hill_true = at(z, hill_rc, 3).mean() - at(z, hill_rc, 45).min()
    hill_got = at(h, hill_rc, 3).mean() - np.median(at(h, hill_rc, 45))
    assert 0.5 * hill_true < hill_got < 1.5 * hill_true
    depth_true = np.percentile(at(z, crater_rc, 36), 90) - at(z, crater_rc, 5).mean()
    depth_got = np.percentile(at(h, crater_rc, 36), 90) - at(h, crater_rc, 5).mean()
    assert 0.5 * depth_true < depth_got < 2.0 * depth_true
    assert corr(up_sun_slope(h, 1.0, az), up_sun_slope(z, 1.0, az)) > 0.8
    # The wrong convention (azimuth from the sun instead of toward it) turns the relief over.
    wrong = photoclinometry(img, 1.0, 45.0, az + 180.0, photometry="lambert")
    assert at(wrong, hill_rc, 3).mean() < np.median(at(wrong, hill_rc, 45))
    assert corr(up_sun_slope(wrong, 1.0, az), up_sun_slope(z, 1.0, az)) < -0.5


def test_shadow_length_gives_crater_depth():
    # A steep crater half in shadow: the shadow's length x tan(e) carries its depth.
    n = 200
    rr, cc = np.mgrid[:n, :n].astype(np.float64)
    r = np.hypot(cc - 100, rr - 100)
    z = np.where(r < 30, 12.0 * ((r / 30) ** 2 - 1), 0.0).astype(np.float32)  # 40 deg walls
    from sim.scene import render_surface

    img = render_surface(z, np.full(z.shape, 0.1, np.float32), 1.0, 20.0, 90.0,
                         noise_seed=None, photometry="lambert")
    assert (img < 20).mean() > 0.01  # there is a shadow
    h = photoclinometry(img, 1.0, 20.0, 90.0, photometry="lambert")
    depth = h[r >= 32].mean() - h[r < 4].mean()
    assert 0.5 * 12.0 < depth < 2.0 * 12.0


def test_steep_pit_wall_takes_the_shadow_drop():
    # A 20 m deep, 60 m wide vertical-walled pit, sun from the east at 30 deg (lunar-Lambert):
    # the lit west wall is brighter than any allowed tilt, so it is left free and takes the
    # drop that the floor's shadow implies; read as a -35 deg slope instead, the pit would
    # come out ~3 m deep with the east plain ~9 m above the west one.
    from sim.scene import render_surface

    n = 300
    rr, cc = np.mgrid[:n, :n].astype(np.float64)
    z = np.where(np.hypot(cc - 150, rr - 150) < 30, -20.0, 0.0).astype(np.float32)
    img = render_surface(z, np.full(z.shape, 0.1, np.float32), 1.0, 30.0, 90.0,
                         noise_seed=None)
    h = photoclinometry(img, 1.0, 30.0, 90.0)
    west, east = h[140:160, 90:110].mean(), h[140:160, 190:210].mean()
    floor = h[140:160, 125:135].mean()
    assert west - floor > 0.4 * 20.0
    assert abs(east - west) < 0.35 * 20.0


def test_given_albedo_removes_albedo_slopes():
    z, _, _ = hill_and_crater()
    rng = np.random.default_rng(3)
    albedo = cv2.GaussianBlur(rng.standard_normal(z.shape).astype(np.float32), (0, 0), 10.0)
    albedo = 1.0 + 0.3 * albedo / albedo.std()
    img = np.clip(lambert_render(z, 1.0, 45.0, 125.0) * albedo, 0, 255).astype(np.uint8)
    truth = up_sun_slope(z, 1.0, 125.0)
    blind = corr(up_sun_slope(photoclinometry(img, 1.0, 45.0, 125.0, photometry="lambert"),
                              1.0, 125.0), truth)
    told = corr(up_sun_slope(photoclinometry(img, 1.0, 45.0, 125.0, albedo=albedo,
                                             photometry="lambert"), 1.0, 125.0), truth)
    assert told > 0.8 and told > blind + 0.1


def test_photoclinometry_bad_input():
    img = np.full((32, 32), 100, np.uint8)
    with pytest.raises(InputError, match="sun elevation"):
        photoclinometry(img, 1.0, 85.0, 0.0)
    with pytest.raises(InputError, match="2-D grayscale"):
        photoclinometry(np.zeros((4, 4, 3), np.uint8), 1.0, 30.0, 0.0)
    with pytest.raises(InputError, match="pixel scale"):
        photoclinometry(img, 0.0, 30.0, 0.0)
    with pytest.raises(InputError, match="albedo"):
        photoclinometry(img, 1.0, 30.0, 0.0, albedo=np.ones((3, 3)))
    # A flat, evenly lit plain has no relief.
    assert np.abs(photoclinometry(img, 1.0, 30.0, 0.0)).max() < 1e-3


def test_deterministic_and_uint16():
    z, _, _ = hill_and_crater(128)
    img8 = lambert_render(z, 1.0, 45.0, 200.0)
    a = photoclinometry(img8, 1.0, 45.0, 200.0)
    np.testing.assert_array_equal(a, photoclinometry(img8, 1.0, 45.0, 200.0))
    b = photoclinometry(img8.astype(np.uint16) * 200, 1.0, 45.0, 200.0)
    np.testing.assert_allclose(a, b, atol=1e-3)  # only the brightness ratio matters


# ---------------------------------------------------------------------------------------------
# photoclinometry against the synthetic scene's truth


@pytest.fixture(scope="module")
def scene512():
    from sim.scene import SceneParams, generate_scene

    return generate_scene(SceneParams(extent_m=512.0, seed=1))


def _away_from_pit(scene, margin_m=40.0):
    fr = scene.frame
    rr, cc = np.mgrid[:fr.rows, :fr.cols]
    col, row = fr.m_to_px(np.array(scene.pit.center_m))
    rim = np.hypot(*(scene.pit.outline_m - np.array(scene.pit.center_m)).T).max()
    reach = rim + scene.params.pit.ramp_setback_m + margin_m
    return np.hypot(rr - row, cc - col) * fr.mpp > reach


def test_scene_slopes_depths_and_azimuth(scene512):
    from sim.scene import render_orbital

    s = scene512
    mpp = s.frame.mpp
    img = render_orbital(s, 30.0, 125.0)
    h = photoclinometry(img, mpp, 30.0, 125.0)
    far = _away_from_pit(s)
    truth = up_sun_slope(s.elevation_m, mpp, 125.0)
    assert corr(up_sun_slope(h, mpp, 125.0), truth, far) > 0.6

    # Crater depths (rim ring mean minus floor minimum), craters >= 15 m clear of the pit.
    fr = s.frame
    rr, cc = np.mgrid[:fr.rows, :fr.cols]
    ratios = []
    for k in s.craters[s.craters["diameter_m"] >= 15.0]:
        col, row = fr.m_to_px(np.array([k["x_m"], k["y_m"]]))
        rad = k["diameter_m"] / 2 / mpp
        if min(col, row) < rad or max(col, row) > fr.cols - 1 - rad or not far[int(row), int(col)]:
            continue
        d = np.hypot(rr - row, cc - col)
        ring, floor = (d > 0.9 * rad) & (d < 1.2 * rad), d < 0.5 * rad
        ratios.append((h[ring].mean() - h[floor].min())
                      / (s.elevation_m[ring].mean() - s.elevation_m[floor].min()))
    ratios = np.array(ratios)
    assert ratios.size >= 20
    assert 0.5 < np.median(ratios) < 2.0
    assert np.mean((ratios > 0.5) & (ratios < 2.0)) > 0.8

    # The sun from the other side: the right azimuth recovers it, the flipped one inverts it.
    img_w = render_orbital(s, 30.0, 305.0)
    truth_w = up_sun_slope(s.elevation_m, mpp, 305.0)
    right = photoclinometry(img_w, mpp, 30.0, 305.0)
    wrong = photoclinometry(img_w, mpp, 30.0, 125.0)
    assert corr(up_sun_slope(right, mpp, 305.0), truth_w, far) > 0.6
    assert corr(up_sun_slope(wrong, mpp, 305.0), truth_w, far) < -0.5


def test_scene_height_error_beats_flat(scene512):
    from sim.scene import render_orbital

    s = scene512
    img = render_orbital(s, 30.0, 125.0)
    h = photoclinometry(img, s.frame.mpp, 30.0, 125.0)
    far = _away_from_pit(s)
    # Compare relief on scales up to ~20 m (longer wavelengths are poorly constrained).
    z = s.elevation_m - cv2.GaussianBlur(s.elevation_m, (0, 0), 20.0)
    hp = h - cv2.GaussianBlur(h, (0, 0), 20.0)
    rms_pc = np.sqrt(np.mean((hp - z)[far] ** 2))
    rms_flat = np.sqrt(np.mean(z[far] ** 2))  # what a flat terrain would score
    assert rms_pc < 0.8 * rms_flat
    assert corr(hp, z, far) > 0.6


# ---------------------------------------------------------------------------------------------
# report line


def test_describe_source():
    assert describe_source("scene") == SCENE_TERRAIN == "scene truth elevation"
    assert describe_source("dem", path="data/nac_dtm.tif") == "dem: data/nac_dtm.tif"
    assert (describe_source("photoclinometry", sun_elevation_deg=30.0, sun_azimuth_deg=125.5)
            == "photoclinometry (sun el 30 deg, az 125.5 deg)")
    with pytest.raises(ValueError, match=r"terrain source kind must be one of \('scene',"):
        describe_source("lidar")
    with pytest.raises(ValueError, match=r"describe_source\('photoclinometry'\) needs the"):
        describe_source("photoclinometry", sun_elevation_deg=30.0)
