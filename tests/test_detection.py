"""Hazard detection's newer parts: the enclosed-region defect, the sun (given, from a sidecar,
estimated, bounded by the shadows), the resolution check, the pit's size bounds, and the real
NAC tiles (skipped locally when the shared data are absent, a failure under CI)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from planner.config import BandConfig, LanderConfig, MissionConfig, SAConfig, config_from_dict
from planner.core.errors import InputError
from planner.core.illumination import Illumination
from planner.core.raster import load_image, read_sidecar
from planner.orbital.hazards import (
    HazardParams,
    detect_hazards,
    evaluate_detection,
    image_resolution,
    read_box_labels,
    shadowed_boxes,
)
from planner.orbital.pit import PitParams, find_pit
from planner.orbital.sun import (
    brightness_of_tilt,
    elevation_from_shadows,
    tilt_from_brightness,
)


def _plain(shape=(300, 300), level=120.0, noise=3.0, seed=0):
    rng = np.random.default_rng(seed)
    return np.full(shape, level) + rng.normal(0.0, noise, shape)


def _enclosed_crater(radius_px: float = 34.5, plain: float = 120.0):
    """The failing geometry at 0.5 m/px: a fresh, fully shadowed 34.5 m crater whose shadow
    is wholly enclosed by other regions (its sunlit rim and bright ejecta halo all round), so
    that no free cell lies in the ring just outside it; the halo in turn lies on the plain.
    Returns the image, the MSER-like masks (the shadow dark, the halo bright) and the
    shadow."""
    rng = np.random.default_rng(0)
    rr, cc = np.mgrid[0:300, 0:300]
    r = np.hypot(cc - 150.0, rr - 150.0)
    shadow = r <= radius_px
    halo = (r > radius_px) & (r <= radius_px + 8)
    img = np.full((300, 300), plain) + rng.normal(0.0, 3.0, (300, 300))
    img[halo] = 190.0
    img[shadow] = 10.0
    return np.clip(img, 0, 255).astype(np.uint8), shadow, halo


def test_enclosed_shadow_keeps_its_cells():
    """The ring outside the shadow holds no free cell: its mean was taken as 0, and core
    trimming (cells darker than the ring by 3 noise sigmas) removed every cell of the shadow.
    The plain's level around it is the reference instead, and the whole shadow stays."""
    from planner.orbital.hazards.mser import filter_parts

    img, shadow, halo = _enclosed_crater()
    dark, bright, _, _ = filter_parts(img, shadow, halo, 3.0, 0.5, HazardParams())
    assert dark[shadow].mean() > 0.99 and bright[halo].mean() > 0.99
    # End to end, whatever the steep-wall test decides about it, the shadow is a hazard.
    for params in (HazardParams(steep_test=False),
                   HazardParams(sun_elevation_deg=20.0, sun_azimuth_deg=270.0)):
        hm = detect_hazards(img, 0.5, params)
        assert hm.occupancy[shadow].mean() > 0.95, params


def test_photometry_round_trip_and_albedo_ceiling():
    for photometry in ("lunar-lambert", "lambert"):
        for e in (10.0, 30.0, 75.0):
            tilt = np.array([-0.9 * e, -0.5 * e, 0.0, 0.5 * (90.0 - e), 0.95 * (90.0 - e)])
            rho = brightness_of_tilt(tilt, e, photometry)
            assert np.all(np.diff(rho) > 0) and rho[2] == pytest.approx(1.0)
            np.testing.assert_allclose(tilt_from_brightness(rho, e, photometry), tilt,
                                       atol=0.05)
            assert tilt_from_brightness(0.0, e, photometry) == pytest.approx(-e)
    # Lambert: a wall facing the sun is at most 1 / sin(e) as bright as the plain.
    assert brightness_of_tilt(60.0, 30.0, "lambert") == pytest.approx(2.0)


def test_elevation_from_shadows_inverts_the_bowl():
    # A paraboloid of depth/diameter 0.2: L / D = 1 - tan(e) / 0.8.
    for e in (8.0, 15.0, 25.0, 35.0):
        frac = 1.0 - np.tan(np.radians(e)) / 0.8
        run = np.full(5, 100.0 * frac)
        assert elevation_from_shadows(run, np.full(5, 100.0), np.full(5, 10.0)) == \
            pytest.approx(e, abs=1e-6)
    with pytest.raises(InputError):
        elevation_from_shadows(np.array([]), np.array([]), np.array([]))


@pytest.fixture(scope="module")
def scene():
    from sim.scene import SceneParams, generate_scene

    return generate_scene(SceneParams(seed=3, extent_m=1024.0))


@pytest.mark.parametrize("elevation", [15.0, 30.0, 45.0])
def test_sun_estimated_on_the_builtin_scene(scene, elevation):
    """The scene's truth is known: the estimated elevation lies within 8 deg of it and the
    azimuth within 10 deg; with the elevation given, the estimate is not made and the source
    says so."""
    from sim.scene import render_orbital

    image = render_orbital(scene, sun_elevation_deg=elevation, sun_azimuth_deg=135.0)
    hm = detect_hazards(image, 1.0)
    sun = hm.sun
    assert sun.elevation_source == "estimated" and sun.azimuth_source == "estimated"
    assert abs(sun.sun_elevation_deg - elevation) <= 8.0, sun
    assert abs((sun.sun_azimuth_deg - 135.0 + 180.0) % 360.0 - 180.0) <= 10.0, sun
    given = detect_hazards(image, 1.0, HazardParams(sun_elevation_deg=elevation,
                                                    sun_azimuth_deg=135.0)).sun
    assert given.elevation_source in ("given", "bounded")
    assert given.azimuth_source == "given" and given.sun_azimuth_deg == 135.0


def test_a_refuted_elevation_is_bounded_by_the_shadows(scene):
    """Long shadows under a 12 deg sun refute a guessed 60 deg: the elevation used is lowered
    to the shadows' bound, and the map is then the same as with a lower guess."""
    from sim.scene import render_orbital

    image = render_orbital(scene, sun_elevation_deg=12.0, sun_azimuth_deg=135.0)
    hi = detect_hazards(image, 1.0, HazardParams(sun_elevation_deg=60.0, sun_azimuth_deg=135.0))
    assert hi.sun.elevation_source == "bounded" and hi.sun.given_elevation_deg == 60.0
    assert hi.sun.sun_elevation_deg == pytest.approx(hi.sun.elevation_bound_deg)
    assert hi.sun.sun_elevation_deg < 35.0
    lo = detect_hazards(image, 1.0, HazardParams(sun_elevation_deg=hi.sun.sun_elevation_deg,
                                                 sun_azimuth_deg=135.0))
    assert np.array_equal(hi.occupancy, lo.occupancy)


def test_sidecar_gives_the_image_its_sun(tmp_path):
    img = _plain((64, 64)).astype(np.uint8)
    png = tmp_path / "site.png"
    cv2.imwrite(str(png), img)
    assert load_image(png, 1.0).illumination == Illumination() and \
        load_image(png, 1.0).metadata is None
    (tmp_path / "site.json").write_text(json.dumps({"sun_elevation_deg": 25.0,
                                                    "sun_azimuth_deg": 490.0, "note": "x"}))
    im = load_image(png, 1.0)
    assert im.illumination == Illumination(25.0, 130.0) and im.metadata.endswith("site.json")
    # IMAGE.png.json is read too; either angle may be missing.
    (tmp_path / "site.json").unlink()
    (tmp_path / "site.png.json").write_text(json.dumps({"sun_elevation_deg": 12}))
    assert load_image(png, 1.0).illumination == Illumination(12.0, None)
    for bad in ("{not json", json.dumps([1, 2]), json.dumps({"sun_elevation_deg": 95})):
        (tmp_path / "site.png.json").write_text(bad)
        with pytest.raises(InputError, match=r"site\.png\.json"):
            load_image(png, 1.0)
    with pytest.raises(InputError, match="sun_elevation_deg"):
        read_sidecar(tmp_path / "site.png.json")


def test_resolution_names_what_the_image_cannot_show():
    assert image_resolution(1.0, 2.0).resolved
    coarse = image_resolution(12.5, 2.0)
    assert not coarse.resolved and coarse.smallest_hazard_m == 25.0
    assert "25 m" in coarse.message() and "2 m" in coarse.message()
    for bad in (0.0, -1.0, float("nan"), True):
        with pytest.raises(InputError):
            image_resolution(bad, 2.0)


def _small_cfg(**changes) -> MissionConfig:
    return MissionConfig(requirement_m=150.0, optimizer="field", lander=LanderConfig(10.0),
                         band=BandConfig(60.0, 200.0, 400), sa=SAConfig(iterations=5),
                         **changes)


def test_coarse_image_refused_unless_told_and_recorded(tmp_path):
    """At 2 m/px a 2 m hazard is one pixel: planning refuses, names both sizes and the switch;
    told to go on, it plans and plan.json says what the image could not show (and reads back)."""
    from planner.mission import plan_mission
    from planner.plan_io import load_plan, save_plan
    from sim.scene import SceneParams, generate_scene, render_orbital

    scene = generate_scene(SceneParams(seed=0, extent_m=512.0, mpp=2.0))
    image = render_orbital(scene)
    with pytest.raises(InputError, match=r"4 m .*2 m hazards.*allow_unresolved"):
        plan_mission(image, 2.0, _small_cfg(), sun_elevation_deg=30.0)
    plan = plan_mission(image, 2.0, _small_cfg(allow_unresolved=True), sun_elevation_deg=30.0)
    assert plan.site.resolution is not None and not plan.site.resolution.resolved
    doc = plan.to_dict()
    assert doc["site"]["resolution"]["smallest_hazard_m"] == 4.0
    assert doc["site"]["resolution"]["resolved"] is False
    assert doc["config"]["allow_unresolved"] is True
    assert doc["site"]["sun"]["elevation_source"] == "given"
    save_plan(plan, tmp_path)
    back = load_plan(tmp_path)
    assert back.site.resolution == plan.site.resolution and back.site.sun == plan.site.sun
    # The config switch is a config key like any other.
    assert config_from_dict({"allow_unresolved": True}).allow_unresolved


def test_pit_bounds_come_from_the_scale():
    """A 12-pixel dark spot at 12.5 m/px (150 m, inside the old fixed 30-300 m bounds) is not
    taken for the target; the same spot spanning enough pixels is."""
    img = _plain((200, 200), noise=2.0).astype(np.float64)
    cv2.circle(img, (100, 100), 6, 15.0, -1)
    img8 = np.clip(img, 0, 255).astype(np.uint8)
    with pytest.raises(InputError, match="no pit"):
        find_pit(img8, 12.5)
    big = _plain((400, 400), noise=2.0)
    cv2.circle(big, (200, 200), 30, 15.0, -1)
    pit = find_pit(np.clip(big, 0, 255).astype(np.uint8), 2.0)
    assert pit.equivalent_diameter_m == pytest.approx(120.0, rel=0.1)
    # The bound can be set: a pit of 12 pixels is accepted when the config says so.
    loose = find_pit(img8, 12.5, params=PitParams(min_diameter_px=10.0))
    assert loose.equivalent_diameter_m == pytest.approx(150.0, rel=0.15)
    assert PitParams().min_diameter(12.5) == 250.0 and PitParams().min_diameter(0.5) == 30.0
    with pytest.raises(InputError):
        PitParams(min_diameter_px=0.0).validate()


def _nac_tiles(nac_dir, every=2, first=1):
    """The NAC tiles not used to tune (the odd ones by name; the even ones were), with their
    labels (centre, diameter px) and which cast a shadow."""
    out = []
    for png in sorted(nac_dir.glob("*.png"))[first::every]:
        img = cv2.imread(str(png), cv2.IMREAD_UNCHANGED)
        centres, diam, boxes = read_box_labels(png.with_suffix(".txt"))
        out.append((img, centres, diam, shadowed_boxes(img, boxes)))
    return out


def test_nac_fresh_craters_found_whatever_the_guessed_sun(nac_dir):
    """On the held-out NAC tiles: the shadow-casting craters of 4 m and more are found
    (recall >= 0.93 pooled, 0.96-0.97 measured) whether the elevation is estimated, guessed
    at 20 or at 45 deg (the old steep-wall test swung from 0.49 to 0.85); the ground marked
    stays under a fifth (0.11-0.12 measured)."""
    recalls = {}
    for elev in (None, 20.0, 45.0):
        hit = n = 0
        marked = []
        for img, centres, diam, fresh in _nac_tiles(nac_dir):
            hm = detect_hazards(img, 0.5, HazardParams(sun_elevation_deg=elev))
            s = evaluate_detection(hm.occupancy, centres, diam, recall_mask=fresh & (diam >= 8))
            hit, n = hit + s.n_truth_detected, n + s.n_truth
            marked.append(hm.occupancy.mean())
        recalls[elev] = hit / n
        assert recalls[elev] >= 0.93, recalls
        assert np.mean(marked) <= 0.2, (elev, np.mean(marked))
    assert max(recalls.values()) - min(recalls.values()) <= 0.03, recalls
