"""MSER hazard detection: drawn scenes with known hazards, the real Nanedi image, scoring, CLI."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from planner.core.errors import InputError
from planner.orbital.hazards import (
    DetectionScore,
    HazardParams,
    detect_hazards,
    evaluate_detection,
    to_uint8,
)


def _sun(az_deg: float) -> np.ndarray:
    a = np.deg2rad(az_deg)
    return np.array([np.sin(a), -np.cos(a)])  # toward the sun, (col, row)


def draw(shape=(400, 400), mpp=1.0, craters=(), rocks=(), az=270.0, seed=0, noise=4.0,
         background=128.0):
    """Grey plain with blur and noise; craters (col, row, d_m) as a shadow lune on the sun
    side and a bright crescent on the far wall; rocks as a bright disc casting a shadow away
    from the sun."""
    rng = np.random.default_rng(seed)
    img = np.full(shape, background)
    rr, cc = np.mgrid[0:shape[0], 0:shape[1]]
    s = _sun(az)
    for x, y, d in craters:
        r = d / 2 / mpp
        inside = (cc - x) ** 2 + (rr - y) ** 2 <= r * r
        lit = (cc - (x - s[0] * 0.9 * r)) ** 2 + (rr - (y - s[1] * 0.9 * r)) ** 2 <= r * r
        img[inside & ~lit] = 35
        img[inside & lit & (((cc - x) * s[0] + (rr - y) * s[1]) < -0.3 * r)] = 205
    for x, y, d in rocks:
        r = d / 2 / mpp
        inside = (cc - x) ** 2 + (rr - y) ** 2 <= r * r
        shadow = (cc - (x - s[0] * r)) ** 2 + (rr - (y - s[1] * r)) ** 2 <= r * r
        img[shadow & ~inside] = 35
        img[inside] = 215
    # A camera's point-spread function: edges ramp over a pixel or so, as in real images.
    img = cv2.GaussianBlur(img, (0, 0), 0.7)
    img += rng.normal(0.0, noise, shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def _population(seed=1, n_craters=40, n_rocks=12, size=400, mpp=1.0):
    """Non-overlapping craters 2-20 m and rocks 2-5 m, well inside the image."""
    rng = np.random.default_rng(seed)
    items: list[tuple[float, float, float]] = []
    while len(items) < n_craters + n_rocks:
        d = rng.uniform(2, 20) if len(items) < n_craters else rng.uniform(2, 5)
        x, y = rng.uniform(25, size - 25, 2)
        if all(np.hypot(x - a, y - b) > (d + c) / mpp + 6 for a, b, c in items):
            items.append((x, y, d))
    return items[:n_craters], items[n_craters:]


@pytest.mark.parametrize("az", [270.0, 90.0, 30.0])
def test_drawn_hazards_found_and_classified(az):
    craters, rocks = _population()
    img = draw(craters=craters, rocks=rocks, az=az)
    hm = detect_hazards(img, 1.0)
    truth = np.array(craters + rocks)
    score = evaluate_detection(hm.occupancy, truth[:, :2], truth[:, 2])
    # Hazards of 2 m at 1 m/px are at the resolution limit: allow one miss in 52.
    assert score.recall >= 0.98, score
    assert score.precision >= 0.95, score  # noise specks are rejected
    # Sun direction estimated from the crater shading (craters dominate).
    assert hm.sun_azimuth_deg is not None
    err = (hm.sun_azimuth_deg - az + 180.0) % 360.0 - 180.0
    assert abs(err) < 15.0
    # Each truth hazard's nearest region has the right kind.
    centres = np.array([r.center_px for r in hm.regions])
    kinds = [r.kind for r in hm.regions]
    right = 0
    for i, (x, y, _) in enumerate(craters + rocks):
        j = int(np.argmin(np.hypot(centres[:, 0] - x, centres[:, 1] - y)))
        right += kinds[j] == ("crater" if i < len(craters) else "rock")
    assert right >= 0.8 * len(truth)


def test_region_geometry_and_occupancy_consistent():
    img = draw(craters=[(100.0, 120.0, 16.0)], rocks=[(300.0, 250.0, 4.0)])
    hm = detect_hazards(img, 1.0, HazardParams(sun_azimuth_deg=270.0))
    assert len(hm.regions) == 2
    crater = min(hm.regions, key=lambda r: np.hypot(r.center_px[0] - 100, r.center_px[1] - 120))
    assert np.hypot(crater.center_px[0] - 100, crater.center_px[1] - 120) < 3.0
    # Shadow + lit wall + margin: about the crater's size, not a fragment of it.
    assert 12.0 <= crater.equivalent_diameter_m <= 24.0
    assert crater.has_dark and crater.has_bright and crater.kind == "crater"
    # Labels, occupancy and pixel lists agree.
    assert hm.occupancy.sum() == sum(len(r.pixels) for r in hm.regions)
    for i, r in enumerate(hm.regions):
        assert np.all(hm.labels[r.pixels[:, 1], r.pixels[:, 0]] == i + 1)
        ring = r.outline_px()
        assert ring.shape[1] == 2 and len(ring) >= 4


def test_mpp_converts_size_bounds():
    # A 6-px dark disc is a 6 m hazard at 1 m/px but a 0.6 m speck at 0.1 m/px (below 2 m).
    img = np.full((200, 200), 128, np.uint8)
    cv2.circle(img, (100, 100), 3, 30, -1)
    assert detect_hazards(img, 1.0).occupancy.any()
    assert not detect_hazards(img, 0.1).occupancy.any()
    # A 300 m dark region is terrain at 1 m/px (over max_diameter_m); a 150 m one is not.
    for radius_px, hazard in ((150, False), (75, True)):
        big = np.full((500, 500), 128, np.uint8)
        cv2.circle(big, (250, 250), radius_px, 30, -1)
        big = cv2.GaussianBlur(big, (0, 0), 0.7)
        assert detect_hazards(big, 1.0).occupancy[250, 250] == hazard


def test_pure_noise_gives_no_hazards():
    img = draw(noise=6.0, seed=3)
    assert detect_hazards(img, 1.0).occupancy.sum() == 0


def test_bright_and_dark_polarities():
    img = np.full((200, 200), 128, np.uint8)
    cv2.circle(img, (50, 50), 5, 20, -1)
    cv2.circle(img, (150, 150), 5, 240, -1)
    hm = detect_hazards(img, 1.0)
    pol = {(round(r.center_px[0] / 50), round(r.center_px[1] / 50)): r.polarity
           for r in hm.regions}
    assert pol == {(1, 1): "dark", (3, 3): "bright"}


def test_uint16_and_dim_images_match_uint8():
    craters, rocks = _population(seed=4, n_craters=20, n_rocks=5)
    img = draw(craters=craters, rocks=rocks)
    ref = detect_hazards(img, 1.0).occupancy
    # 8-bit data saved as 16 bits (levels spaced by 257, offset): mapped back level for level.
    img16 = (img.astype(np.uint16) * 257 + 3).astype(np.uint16)
    assert np.array_equal(detect_hazards(img16, 1.0).occupancy, ref)
    # True 16-bit data spanning 0..60000, and a dim 8-bit image at half the contrast (and
    # at a quarter with the MSER step set from the noise): the detector still finds them.
    truth = np.array(craters + rocks)
    wide = (img.astype(np.float64) * 235.0 + np.random.default_rng(0).uniform(0, 200, img.shape))
    dim2 = (img.astype(np.float64) / 2 + 50).astype(np.uint8)
    dim4 = (img.astype(np.float64) / 4 + 50).astype(np.uint8)
    for im, params in ((wide.astype(np.uint16), None), (dim2, None),
                       (dim4, HazardParams(mser_delta=None))):
        occ = detect_hazards(im, 1.0, params).occupancy
        assert evaluate_detection(occ, truth[:, :2], truth[:, 2]).recall >= 0.95


def test_to_uint8_levels():
    a = np.linspace(0, 4000, 10_000).reshape(100, 100).astype(np.uint16)
    b = to_uint8(a)
    assert b.dtype == np.uint8 and b.min() == 0 and b.max() == 255
    assert np.all(np.diff(b.ravel().astype(int)) >= 0)  # monotone
    # Never expanded: 100 used levels stay 100 grey levels, one apart.
    c = to_uint8((np.arange(10_000).reshape(100, 100) % 100).astype(np.uint16))
    assert len(np.unique(c)) == 100 and np.all(np.diff(np.unique(c)) == 1)
    u8 = np.arange(256, dtype=np.uint8).reshape(16, 16)
    assert to_uint8(u8) is u8
    assert np.all(to_uint8(np.full((5, 5), 7, np.uint16)) == 128)


def test_deterministic():
    craters, rocks = _population(seed=5, n_craters=15, n_rocks=5)
    img = draw(craters=craters, rocks=rocks)
    a, b = detect_hazards(img, 1.0), detect_hazards(img, 1.0)
    assert np.array_equal(a.labels, b.labels)
    assert [r.kind for r in a.regions] == [r.kind for r in b.regions]


@pytest.mark.parametrize("image, mpp", [
    (np.zeros((10, 10, 3), np.uint8), 1.0),
    (np.zeros((0, 0), np.uint8), 1.0),
    (np.zeros((2, 50), np.uint8), 1.0),
    (np.zeros((10, 10), np.uint8), 0.0),
    (np.zeros((10, 10), np.uint8), -1.0),
    (np.zeros((10, 10), np.uint8), float("nan")),
    (np.zeros((10, 10), bool), 1.0),
])
def test_bad_inputs(image, mpp):
    with pytest.raises(InputError):
        detect_hazards(image, mpp)


@pytest.mark.parametrize(("change", "field"), [
    ({"min_diameter_m": 5.0, "max_diameter_m": 2.0}, "min_diameter_m"),
    ({"max_margin_m": float("inf")}, "max_margin_m"),
    ({"min_contrast_z": float("nan")}, "min_contrast_z"),
    ({"stretch_percentiles": (0.5, float("inf"))}, "stretch_percentiles"),
    ({"ring_px": 2.5}, "ring_px"),
    ({"mser_delta": True}, "mser_delta"),
    ({"sun_azimuth_deg": float("inf")}, "sun_azimuth_deg"),
    ({"min_fill": 1.5}, "min_fill"),
    ({"max_slope_deg": 95.0}, "max_slope_deg"),
])
def test_bad_params(change, field):
    with pytest.raises(InputError, match=field) as e:
        detect_hazards(np.zeros((10, 10), np.uint8), 1.0, HazardParams(**change))
    assert "\n" not in str(e.value)


def test_hazard_map_from_mask_matches_detected_regions():
    """A given mask's regions are its 8-connected components, numbered as detection numbers
    them (so a map read back from its mask has the detector's regions, in order)."""
    from planner.orbital.hazards import hazard_map_from_mask

    img = draw(craters=[(100.0, 120.0, 16.0), (250.0, 300.0, 10.0)], rocks=[(300.0, 80.0, 4.0)])
    hm = detect_hazards(img, 1.0, HazardParams(sun_azimuth_deg=270.0))
    given = hazard_map_from_mask(hm.occupancy, 1.0)
    np.testing.assert_array_equal(given.labels, hm.labels)
    assert [r.center_px for r in given.regions] == [r.center_px for r in hm.regions]
    assert [r.equivalent_diameter_m for r in given.regions] == \
        [r.equivalent_diameter_m for r in hm.regions]
    assert {r.kind for r in given.regions} == {"unknown"} and given.params is None
    assert given.counts["total"] == len(hm.regions) == 3
    with pytest.raises(InputError, match="boolean"):
        hazard_map_from_mask(hm.occupancy.astype(np.uint8), 1.0)


def test_evaluate_detection_counts():
    occ = np.zeros((100, 100), bool)
    occ[10:13, 10:13] = True  # hits truth 0
    occ[50, 50] = True  # hits truth 1 (on its disc's edge)
    occ[90:95, 90:95] = True  # false alarm
    centres = np.array([[11.0, 11.0], [46.0, 50.0], [70.0, 20.0]])
    diam = np.array([4.0, 8.0, 6.0])  # truth 1 radius 4: cell (50, 50) is 4 px away
    s = evaluate_detection(occ, centres, diam)
    assert isinstance(s, DetectionScore)
    assert (s.n_truth, s.n_truth_detected, s.n_detected, s.n_detected_true) == (3, 2, 3, 2)
    assert s.recall == pytest.approx(2 / 3) and s.precision == pytest.approx(2 / 3)
    # A truth hazard left out of recall still makes its detection a true positive.
    s2 = evaluate_detection(occ, centres, diam, recall_mask=np.array([True, False, True]))
    assert (s2.n_truth, s2.n_truth_detected, s2.n_detected_true) == (2, 1, 2)
    # Just out of reach: radius 3.9 px no longer covers (50, 50).
    s3 = evaluate_detection(occ, centres, np.array([4.0, 7.8, 6.0]))
    assert s3.n_truth_detected == 1
    # Discs running off the image are clipped, not an error.
    s4 = evaluate_detection(occ, np.array([[-2.0, 11.0]]), np.array([30.0]))
    assert s4.n_truth_detected == 1


def test_real_image_recall_sanity(real_dir):
    img = cv2.imread(str(real_dir / "image.png"), cv2.IMREAD_UNCHANGED)
    labels = np.loadtxt(real_dir / "craters.csv", delimiter=",", skiprows=1)  # x_px, y_px, d_px
    hm = detect_hazards(img, 12.5)
    s = evaluate_detection(hm.occupancy, labels[:, :2], labels[:, 2])
    print(f"\nNanedi (12.5 m/px, default params): {s}")
    assert s.recall > 0.3 and s.precision > 0.1, s
    # Sun from the left (SOURCE.md): the estimate must point west-ish.
    assert hm.sun_azimuth_deg is not None and 225.0 <= hm.sun_azimuth_deg <= 335.0


def test_hazards_command(tmp_path):
    import sim.cli

    craters, rocks = _population(seed=6, n_craters=10, n_rocks=4)
    img = draw(craters=craters, rocks=rocks)
    src = tmp_path / "site.png"
    cv2.imwrite(str(src), img.astype(np.uint16) * 200)  # 16-bit input
    out = tmp_path / "out"
    assert sim.cli.main(["hazards", str(src), "--mpp", "1.0", "--out", str(out)]) == 0
    gj = json.loads((out / "hazards.geojson").read_text())
    mask = cv2.imread(str(out / "hazard_mask.png"), cv2.IMREAD_UNCHANGED)
    assert gj["type"] == "FeatureCollection" and len(gj["features"]) >= 10
    assert set(np.unique(mask)) <= {0, 255}
    hm = detect_hazards(img, 1.0)
    assert np.array_equal(mask == 255, hm.occupancy)
    f = gj["features"][0]
    ring = np.array(f["geometry"]["coordinates"][0])
    assert f["geometry"]["type"] == "Polygon" and np.array_equal(ring[0], ring[-1])
    assert f["properties"]["kind"] in ("crater", "rock", "mound", "unknown")
    # centre_m in the site frame: x east, y north, origin at the image centre.
    cx, cy = f["properties"]["centre_px"]
    assert f["properties"]["centre_m"] == pytest.approx([cx - 199.5, 199.5 - cy], abs=0.01)
    # Bad input: one-line error, exit code 2.
    assert sim.cli.main(["hazards", str(tmp_path / "missing.png"), "--mpp", "1"]) == 2


@pytest.mark.parametrize("seed", [0, 1])
def test_recall_on_generated_scene_across_sun_elevations(seed):
    """Without the steep-wall test (every contrasted feature), recall >= 0.9 for truth hazards
    of 2 m and more at sun elevations 10, 30 and 60 deg (matching rule: evaluate_detection);
    precision printed, not asserted."""
    from sim.scene import SceneParams, generate_scene, render_orbital
    scene = generate_scene(SceneParams(seed=seed, extent_m=512.0))
    hz = [h for h in scene.hazards if h.kind != "pit"]  # the pit is planner.orbital.pit's job
    centres = np.array([[h.col, h.row] for h in hz])
    diam_px = np.array([h.diameter_m for h in hz]) / scene.frame.mpp
    big_enough = diam_px * scene.frame.mpp >= 2.0
    assert big_enough.sum() >= 20
    for elevation in (10.0, 30.0, 60.0):
        image = render_orbital(scene, sun_elevation_deg=elevation)
        hm = detect_hazards(image, scene.frame.mpp, HazardParams(steep_test=False))
        s = evaluate_detection(hm.occupancy, centres, diam_px, recall_mask=big_enough)
        print(f"\nscene seed {seed}, sun {elevation:.0f} deg: {s}; "
              f"occupancy {hm.occupancy.mean():.3f}")
        assert s.recall >= 0.9, (elevation, s)


def _render_bowls(elevation_deg: float, degraded_ratio: float) -> tuple[np.ndarray, list]:
    """A smooth 240 m plain with fresh bowls (Pike: depth/D 0.2, rim 0.04 D, ejecta to 3
    radii) and degraded dimples of the same sizes (6, 12, 20 m), rendered at 1 m/px; returns
    the image and the bowls as (col, row, D, fresh)."""
    from sim.scene.render import render_surface

    rr, cc = np.mgrid[0:240, 0:240].astype(float)
    z = np.zeros(rr.shape)
    items = [(x, y, d_m, i % 2 == 0) for i, (x, y, d_m) in enumerate(
        [(60, 60, 12), (180, 60, 12), (60, 180, 20), (180, 180, 20), (120, 120, 6), (40, 120, 6)])]
    for x, y, d_m, fresh in items:
        rho = np.hypot(cc - x, rr - y) / (d_m / 2)
        if fresh:
            d, h = 0.2 * d_m, 0.04 * d_m
            ejecta = h * (np.maximum(rho, 1.0) ** -3 - 1 / 27) / (1 - 1 / 27)
            z += np.where(rho < 1, -d + (d + h) * rho**2, np.where(rho < 3, ejecta, 0.0))
        else:  # a cosine dimple: walls at most atan(pi * depth/D)
            z += np.where(rho < 1, -degraded_ratio * d_m * 0.5 * (1 + np.cos(np.pi * rho)), 0.0)
    img = render_surface(z.astype(np.float32), np.full(z.shape, 0.09, np.float32), 1.0,
                         sun_elevation_deg=elevation_deg, sun_azimuth_deg=125.0, noise_seed=3)
    return img, items


@pytest.mark.parametrize("elevation, degraded_ratio", [(10.0, 0.06), (20.0, 0.06), (30.0, 0.09)])
def test_steepness_keeps_fresh_bowls_and_drops_degraded(elevation, degraded_ratio):
    """Same-sized bowls, rendered with the scene's photometry: with the sun given (its
    label), the fresh ones (walls ~40 deg) stay and the shallow ones (walls 11-16 deg) go;
    without the steep-wall test both are detected (so it is the test that tells them
    apart). Under the 10 and 20 deg suns the shallow ones cast self-shadows: the test tells
    them from the fresh rims' shadows without using the elevation."""
    img, items = _render_bowls(elevation, degraded_ratio)

    def found(hm):
        out = []
        for x, y, d_m, _ in items:
            r = int(d_m // 2)
            out.append(bool(hm.occupancy[y - r:y + r + 1, x - r:x + r + 1].any()))
        return np.array(out)

    fresh = np.array([f for *_, f in items])
    with_sun = found(detect_hazards(img, 1.0, HazardParams(sun_elevation_deg=elevation,
                                                           sun_azimuth_deg=125.0)))
    without = found(detect_hazards(img, 1.0, HazardParams(steep_test=False)))
    assert with_sun[fresh].all() and not with_sun[~fresh].any(), with_sun
    assert without[fresh].all() and without[~fresh].sum() >= 2, without


def test_sun_elevation_validated_and_reported():
    img = draw(craters=[(100.0, 120.0, 16.0)])
    hm = detect_hazards(img, 1.0, HazardParams(sun_elevation_deg=35.0))
    assert hm.sun_elevation_deg == 35.0 and hm.sun.elevation_source == "given"
    # One crater is too few to estimate the elevation from: it stays unknown, and says so.
    alone = detect_hazards(img, 1.0)
    assert alone.sun_elevation_deg is None and alone.sun.elevation_source == "unknown"
    for bad in (0.0, -5.0, 95.0, float("nan")):
        with pytest.raises(InputError, match=r"hazard params"):
            detect_hazards(img, 1.0, HazardParams(sun_elevation_deg=bad))


@pytest.mark.parametrize("seed", [0, 1])
def test_precision_on_generated_scene_with_sun_elevation(seed):
    """With the sun elevation given (as an image label gives it), degraded craters are no
    longer hazards: at 30 and 60 deg recall stays >= 0.9 and precision >= 0.7 (0.82-0.94
    measured), and the occupancy stays within 2x the truth cover (pit included; 0.8-1.3x
    measured; without the elevation: 2.3-2.4x at 30 deg, precision 0.10-0.28)."""
    from sim.scene import SceneParams, generate_scene, render_orbital
    scene = generate_scene(SceneParams(seed=seed, extent_m=512.0))
    hz = [h for h in scene.hazards if h.kind != "pit"]
    centres = np.array([[h.col, h.row] for h in hz])
    diam_px = np.array([h.diameter_m for h in hz]) / scene.frame.mpp
    cover = scene.hazard_mask.mean()
    for elevation in (30.0, 60.0):
        image = render_orbital(scene, sun_elevation_deg=elevation)
        hm = detect_hazards(image, scene.frame.mpp, HazardParams(sun_elevation_deg=elevation))
        s = evaluate_detection(hm.occupancy, centres, diam_px,
                               recall_mask=diam_px * scene.frame.mpp >= 2.0)
        print(f"\nscene seed {seed}, sun {elevation:.0f} deg given: {s}; occupancy "
              f"{hm.occupancy.mean():.3f} (truth {cover:.3f})")
        assert s.recall >= 0.9, (elevation, s)
        assert s.precision >= 0.7, (elevation, s)
        assert hm.occupancy.mean() <= 2.0 * cover, (elevation, hm.occupancy.mean(), cover)
