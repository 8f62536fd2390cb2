"""Orbital rendering: shadows on the anti-sun side that lengthen as the sun drops, crater
interiors shaded away from the sun, photometry, off-nadir parallax, noise, bad angles."""

from __future__ import annotations

import numpy as np
import pytest

from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.core.illumination import lunar_lambert_L
from sim.scene import SceneParams, generate_scene, render_orbital, render_surface
from sim.scene.craters import CRATER_DTYPE, stamp_craters
from sim.scene.render import cast_shadow

N = 160
C = N // 2


def _block(height_m: float = 5.0, half_px: int = 4) -> np.ndarray:
    z = np.zeros((N, N), np.float32)
    z[C - half_px:C + half_px, C - half_px:C + half_px] = height_m
    return z


def _flat_albedo() -> np.ndarray:
    return np.full((N, N), 0.1, np.float32)


def _dark_run(img_line: np.ndarray, start: int, step: int, level: float) -> int:
    n, i = 0, start
    while 0 <= i < img_line.size and img_line[i] < level:
        n += 1
        i += step
    return n


@pytest.mark.parametrize("elev", [30.0, 15.0])
def test_shadow_west_of_block_when_sun_in_east(elev):
    z = _block(5.0)
    img = render_surface(z, _flat_albedo(), 1.0, elev, 90.0, noise_seed=None)
    plain = np.median(img)
    line = img[C].astype(float)
    west = _dark_run(line, C - 5, -1, 0.5 * plain)
    east = _dark_run(line, C + 4, +1, 0.5 * plain)
    assert west == pytest.approx(5.0 / np.tan(np.radians(elev)), abs=1.5)
    assert east == 0


def test_shadow_lengthens_as_sun_drops_and_points_away_from_sun():
    z = _block(5.0)
    lengths = []
    for elev in (60.0, 30.0, 15.0, 8.0):
        sh = cast_shadow(z, 1.0, elev, 0.0)  # sun in the north: shadow to the south (+row)
        lengths.append(int((sh[C + 4:, C] > 0.5).sum()))
        assert (sh[:C - 4, C] < 0.5).all()
    assert lengths == sorted(lengths) and lengths[0] < lengths[-1]
    assert lengths[-1] == pytest.approx(5.0 / np.tan(np.radians(8.0)), abs=2.0)


def test_shadow_direction_follows_oblique_azimuth():
    z = _block(5.0, half_px=2)
    sh = cast_shadow(z, 1.0, 20.0, 135.0)  # sun in the south-east: shadow to the north-west
    rr, cc = np.nonzero(sh > 0.5)
    d_col, d_row = cc.mean() - C, rr.mean() - C
    assert d_col < -3 and d_row < -3  # west (col down) and north (row down)


def test_crater_interior_dark_on_sun_side_wall():
    frame = GridFrame((N, N), 1.0)
    z = np.zeros(frame.shape, np.float32)
    t = np.zeros(1, dtype=CRATER_DTYPE)
    t[0] = (0.0, 0.0, 40.0, 8.0, 1.6, True)
    stamp_craters(z, frame, t)
    img = render_surface(z, _flat_albedo(), 1.0, 30.0, 90.0, noise_seed=None).astype(float)
    c = int(frame.m_to_px(np.array([0.0, 0.0]))[0])
    east_wall = img[c - 3:c + 3, c + 8:c + 18].mean()  # faces west, away from the sun
    west_wall = img[c - 3:c + 3, c - 18:c - 8].mean()  # faces east, toward the sun
    assert east_wall < 0.3 * np.median(img) < west_wall
    assert west_wall > 1.3 * np.median(img)  # sunlit wall is brighter than the plain


def test_lunar_lambert_weight_and_lambert_option():
    assert lunar_lambert_L(0.0) == 1.0
    assert lunar_lambert_L(60.0) < lunar_lambert_L(30.0) < 1.0
    z = np.zeros((N, N), np.float32)
    slope = np.linspace(0, 20, N, dtype=np.float32)[None, :].repeat(N, 0)  # rises east
    z += slope
    a = render_surface(z, _flat_albedo(), 1.0, 30.0, 90.0, noise_seed=None)
    b = render_surface(z, _flat_albedo(), 1.0, 30.0, 90.0, noise_seed=None, photometry="lambert")
    assert not np.array_equal(a, b)
    with pytest.raises(InputError, match=r"photometry must be one of \('lunar-lambert', '"):
        render_surface(z, _flat_albedo(), 1.0, 30.0, 90.0, photometry="hapke")


@pytest.mark.parametrize(("view_az", "axis", "sign"), [(90.0, 1, +1), (0.0, 0, -1)])
def test_off_nadir_parallax_shift(view_az, axis, sign):
    z = _block(10.0, half_px=3)
    alb = _flat_albedo()
    alb[z > 0] = 0.4  # bright block top
    nadir = render_surface(z, alb, 1.0, 90.0, 0.0, noise_seed=None)
    tilted = render_surface(z, alb, 1.0, 90.0, 0.0, off_nadir_deg=30.0,
                            view_azimuth_deg=view_az, noise_seed=None)

    def centroid(img):
        rr, cc = np.nonzero(img > 200)
        return np.array([rr.mean(), cc.mean()])

    shift = centroid(tilted) - centroid(nadir)
    assert shift[axis] == pytest.approx(sign * 10.0 * np.tan(np.radians(30.0)), abs=1.0)
    assert abs(shift[1 - axis]) < 0.5


def test_noise_is_seeded():
    z = _block()
    a = render_surface(z, _flat_albedo(), 1.0, 30.0, 90.0, noise_seed=1)
    b = render_surface(z, _flat_albedo(), 1.0, 30.0, 90.0, noise_seed=1)
    c = render_surface(z, _flat_albedo(), 1.0, 30.0, 90.0, noise_seed=2)
    clean = render_surface(z, _flat_albedo(), 1.0, 30.0, 90.0, noise_seed=None)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert 1.0 < np.std(a.astype(float) - clean) < 8.0


@pytest.mark.parametrize("kw", [{"sun_elevation_deg": 0.0}, {"sun_elevation_deg": 95.0},
                                {"off_nadir_deg": 60.0}, {"sun_azimuth_deg": float("inf")}])
def test_bad_angles_rejected(kw):
    with pytest.raises(InputError):
        render_surface(_block(), _flat_albedo(), 1.0, **{"sun_elevation_deg": 30.0, **kw})


def test_scene_image_pit_dark_plain_midgrey_rocks_shown():
    s = generate_scene(SceneParams(extent_m=512.0))
    floor = s.elevation_m < -45.0
    assert floor.sum() > 2000
    dark = {}
    for elev in (10.0, 30.0, 60.0):
        img = render_orbital(s, sun_elevation_deg=elev)
        assert img.dtype == np.uint8 and img.shape == s.frame.shape
        assert 90 < np.median(img) < 130  # exposure keeps the plain mid-grey
        dark[elev] = float((img[floor] < 20).mean())
    # The 50 m walls shadow the whole floor at low sun (~87 m at 30 deg) and about a third of
    # it at 60 deg (29 m of a ~100 m floor).
    assert dark[10.0] > 0.95 and dark[30.0] > 0.7
    assert 0.1 < dark[60.0] < dark[30.0]
    # Rocks are in the rendering: removing them changes the image where big rocks sit.
    with_rocks = render_orbital(s, 30.0, noise_seed=3)
    s.rocks = s.rocks[:0]
    s._rock_layer = None
    bare = render_orbital(s, 30.0, noise_seed=3)
    assert (with_rocks != bare).mean() > 0.001
