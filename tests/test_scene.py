"""The generated scene: determinism, crater population and profiles, hazards and their mask,
rocks kept out of the bare elevation, the pit, and the calibrated viable-LZ fraction."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planner.core.errors import InputError
from planner.core.frames import GridFrame
from sim.scene import (
    CraterParams,
    MoundParams,
    RockParams,
    SceneParams,
    generate_scene,
    viable_lz_fraction,
)
from sim.scene.craters import CRATER_DTYPE, stamp_craters
from sim.scene.sfd import TraskEquilibrium

SMALL = SceneParams(extent_m=512.0)


@pytest.fixture(scope="module")
def default_scene():
    return generate_scene()


@pytest.fixture(scope="module")
def small_scene():
    return generate_scene(SMALL)


def test_same_seed_same_scene_other_seed_differs(small_scene):
    again = generate_scene(SMALL)
    assert again.elevation_m.dtype == np.float32
    assert np.array_equal(again.elevation_m, small_scene.elevation_m)
    assert np.array_equal(again.rocks, small_scene.rocks)
    assert again.hazards == small_scene.hazards
    other = generate_scene(dataclasses.replace(SMALL, seed=1))
    assert not np.array_equal(other.elevation_m, small_scene.elevation_m)


def test_grid_follows_extent_and_mpp():
    s = generate_scene(SceneParams(extent_m=256.0, mpp=2.0, pit=None))
    assert s.frame == GridFrame((128, 128), 2.0)
    assert s.elevation_m.shape == s.albedo.shape == s.hazard_mask.shape == (128, 128)


@pytest.mark.parametrize("mpp", [0.3, 4.5, float("nan")])
def test_bad_mpp_rejected(mpp):
    with pytest.raises(InputError):
        generate_scene(SceneParams(extent_m=256.0, mpp=mpp))


def test_bad_params_rejected():
    with pytest.raises(InputError,
                       match=r"pit \(centre \(0\.0, 0\.0\) m, reach 80\.0 m\) must"):
        generate_scene(SceneParams(extent_m=128.0))  # the pit does not fit
    with pytest.raises(InputError, match=r"seed must be an integer >= 0, got -1"):
        generate_scene(SceneParams(seed=-1))
    with pytest.raises(InputError, match=r"crater fresh_fraction must be in \[0, 1\], got"):
        generate_scene(SceneParams(craters=CraterParams(fresh_fraction=1.5)))
    with pytest.raises(InputError, match=r"unknown SceneParams field\(s\)"):
        SceneParams.from_dict({"seed": 0, "colour": "grey"})


def test_crater_counts_follow_sfd_per_bin():
    p = SceneParams(extent_m=1024.0, pit=None)
    s = generate_scene(p)
    area = 1024.0**2
    sfd = TraskEquilibrium()
    counts, _ = np.histogram(s.craters["diameter_m"], bins=[2, 3, 4, 6, 10, 20, 50, 300])
    edges = [2, 3, 4, 6, 10, 20, 50, 300]
    for lo, hi, got in zip(edges[:-1], edges[1:], counts, strict=True):
        want = sfd.expected_count(area, lo, hi)
        assert abs(got - want) <= 4 * np.sqrt(want) + 2, (lo, hi, got, want)
    # Freshness: a Bernoulli draw with the configured fraction (binomial, 4 sigma).
    n = s.craters.size
    f = p.craters.fresh_fraction
    assert abs(s.craters["fresh"].sum() - n * f) <= 4 * np.sqrt(n * f * (1 - f))


def test_crater_shape_ratios_in_table(small_scene):
    c = small_scene.craters
    fresh, old = c[c["fresh"]], c[~c["fresh"]]
    assert fresh.size > 20
    ratio = fresh["depth_m"] / fresh["diameter_m"]
    assert ratio.mean() == pytest.approx(0.2, abs=0.01)  # Pike 1974
    rim = fresh["rim_m"] / fresh["diameter_m"]
    assert rim.min() >= 0.02 - 1e-3 and rim.max() <= 0.06 + 1e-3
    assert (old["depth_m"] / old["diameter_m"]).max() <= 0.10 + 1e-3


def test_stamped_profiles_fresh_bowl_and_degraded_dimple():
    frame = GridFrame((201, 201), 1.0)
    table = np.zeros(2, dtype=CRATER_DTYPE)
    table[0] = (-45.0, 0.0, 40.0, 8.0, 1.6, True)  # d/D 0.2, rim 0.04 D
    table[1] = (45.0, 0.0, 40.0, 2.4, 0.2, False)  # d/D 0.06
    z = np.zeros(frame.shape, np.float32)
    stamp_craters(z, frame, table)
    c0, r0 = frame.m_to_px(np.array([-45.0, 0.0]))
    c1, _ = frame.m_to_px(np.array([45.0, 0.0]))
    row = z[int(r0)]
    assert row[int(c0)] == pytest.approx(-8.0, abs=0.05)  # floor at -depth
    fresh_rim = row[int(c0) - 25:int(c0) - 15].max()
    assert fresh_rim == pytest.approx(1.6, abs=0.1)  # rim crest at R = 20 m
    # Ejecta at 2R: h (1/8 - 1/27) / (1 - 1/27).
    assert row[int(c0) - 40] == pytest.approx(1.6 * (1 / 8 - 1 / 27) / (1 - 1 / 27), abs=0.02)
    assert row[int(c1)] == pytest.approx(-2.4, abs=0.05)
    assert row[int(c1)] > row[int(c0)] + 5.0  # degraded is much shallower
    # The fresh bowl is steeper than the degraded dimple.
    assert np.abs(np.diff(row[int(c0) - 20:int(c0)])).max() > \
        2 * np.abs(np.diff(row[int(c1) - 20:int(c1)])).max()


def test_hazards_are_fresh_craters_big_rocks_mounds_pit(small_scene):
    s = small_scene
    kinds = {h.kind for h in s.hazards}
    assert kinds >= {"crater", "mound", "pit"}
    craters = {(h.x_m, h.y_m) for h in s.hazards_of("crater")}
    fresh = s.craters[s.craters["fresh"]]
    assert craters == {(float(c["x_m"]), float(c["y_m"])) for c in fresh}
    old = s.craters[~s.craters["fresh"]]
    assert not craters & {(float(c["x_m"]), float(c["y_m"])) for c in old}
    assert len(s.hazards_of("mound")) == s.params.mounds.count
    assert all(h.diameter_m >= 2.0 for h in s.hazards_of("rock"))
    pit = s.hazards_of("pit")[0]
    assert pit.depth_m == 50.0 and pit.height_m is None
    for h in s.hazards:
        assert s.hazard_mask[round(h.row), round(h.col)]
    # An independent raster of the same truth, in site metres: every cell whose centre lies in
    # a hazard's disc (or holds its centre), and inside the pit's outline polygon.
    want, pit_edge = _truth_raster(s)
    differ = want != s.hazard_mask
    assert not (differ & ~pit_edge).any(), np.argwhere(differ & ~pit_edge)[:5]
    # at most one cell per cell of outline length (the pixel rasteriser fills its boundary)
    ring = s.pit.outline_m
    perimeter_px = np.hypot(*(np.roll(ring, -1, axis=0) - ring).T).sum() / s.frame.mpp
    assert differ.sum() <= perimeter_px


def _inside_polygon(x: np.ndarray, y: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd rule: True for points inside the closed polygon ``(n, 2)``."""
    inside = np.zeros(x.shape, bool)
    for (x0, y0), (x1, y1) in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        crosses = (y0 > y) != (y1 > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
        inside ^= crosses & (x < xc)
    return inside


def _truth_raster(s) -> tuple[np.ndarray, np.ndarray]:
    rows, cols = np.mgrid[:s.frame.rows, :s.frame.cols]
    xy = s.frame.px_to_m(np.stack([cols, rows], -1).astype(np.float64))
    x, y = xy[..., 0], xy[..., 1]
    want = np.zeros(s.frame.shape, bool)
    for h in s.hazards:
        if h.kind == "pit":
            continue
        r = h.diameter_m / 2.0
        win = (np.abs(x - h.x_m) <= r + 1) & (np.abs(y - h.y_m) <= r + 1)
        want[win] |= np.hypot(x[win] - h.x_m, y[win] - h.y_m) <= r * (1 + 1e-9)
        c, rr = np.floor(s.frame.m_to_px(np.array([h.x_m, h.y_m])) + 0.5).astype(int)
        if 0 <= rr < s.frame.rows and 0 <= c < s.frame.cols:
            want[rr, c] = True
    pit = _inside_polygon(x, y, s.pit.outline_m)
    # cells within one cell of the outline: rounding the polygon to pixels may go either way
    d = np.full(s.frame.shape, np.inf)
    for a, b in zip(s.pit.outline_m, np.roll(s.pit.outline_m, -1, axis=0), strict=True):
        ab = b - a
        t = np.clip(((x - a[0]) * ab[0] + (y - a[1]) * ab[1]) / max(ab @ ab, 1e-12), 0, 1)
        d = np.minimum(d, np.hypot(x - a[0] - t * ab[0], y - a[1] - t * ab[1]))
    edge = d <= 1.0 * s.frame.mpp
    return want | pit, edge


def test_small_rocks_are_in_table_not_in_mask():
    # Only rocks: no pit, no mounds, no fresh craters; a rocky k gives rocks >= 2 m too.
    p = SceneParams(extent_m=256.0, pit=None, mounds=MoundParams(count=0),
                    craters=CraterParams(fresh_fraction=0.0), rocks=RockParams(k=0.2))
    s = generate_scene(p)
    big = s.rocks[s.rocks["diameter_m"] >= 2.0]
    small = s.rocks[s.rocks["diameter_m"] < 2.0]
    assert big.size >= 3 and small.size > 50 * big.size
    assert len(s.hazards_of("rock")) == big.size == len(s.hazards)
    discs = np.sum(np.pi * (big["diameter_m"] / 2) ** 2)
    assert 0.6 * discs <= s.hazard_mask.sum() <= discs + 4 * big.size
    # The small rocks cover far more ground than the mask holds.
    assert np.sum(np.pi * (small["diameter_m"] / 2) ** 2) > 3 * s.hazard_mask.sum()


def test_rocks_are_not_in_bare_elevation_but_in_surface(small_scene):
    rocky = generate_scene(dataclasses.replace(SMALL, rocks=RockParams(k=0.1)))
    assert rocky.rocks.size > 2 * small_scene.rocks.size
    assert np.array_equal(rocky.elevation_m, small_scene.elevation_m)
    surf = rocky.surface_m()
    assert (surf >= rocky.elevation_m).all()
    big = rocky.rocks[np.argmax(rocky.rocks["diameter_m"])]
    c, r = np.rint(rocky.frame.m_to_px(np.array([big["x_m"], big["y_m"]]))).astype(int)
    lift = surf[r, c] - rocky.elevation_m[r, c]
    assert lift == pytest.approx(big["height_m"], rel=0.35)
    assert big["z_m"] == pytest.approx(rocky.elevation_m[r, c], abs=0.3)
    # Rocks well below a pixel barely change the pixel (sensor integrates its area).
    tiny = rocky.rocks[rocky.rocks["diameter_m"] < 0.4]
    assert tiny.size > 100
    x = rocky.frame.m_to_px(np.stack([tiny["x_m"], tiny["y_m"]], -1))
    cc, rr = np.rint(x).astype(int).T
    ok = (cc >= 0) & (cc < rocky.frame.cols) & (rr >= 0) & (rr < rocky.frame.rows)
    assert np.median((surf - rocky.elevation_m)[rr[ok], cc[ok]]) < 0.05


def test_pit_is_deepest_with_east_ramp(default_scene):
    s = default_scene
    e = s.elevation_m
    pit_cells = np.zeros_like(s.hazard_mask)
    import cv2
    cv2.fillPoly(pit_cells.view(np.uint8),
                 [np.rint(s.pit.outline_px).astype(np.int32).reshape(-1, 1, 2)], 1)
    near = cv2.dilate(pit_cells.view(np.uint8), np.ones((11, 11), np.uint8)).astype(bool)
    assert e[pit_cells].min() == pytest.approx(-50.0, abs=6.0)
    assert e[pit_cells].min() < e[~near].min() - 5.0
    # East ramp: 20 m inside the east rim the ground is well above the floor, while 20 m inside
    # the west rim it is the floor.
    f = s.frame
    a, b, th = s.pit.axes
    t = np.radians(th)
    r_e = 1.0 / np.hypot(np.sin(t) / (a / 2), np.cos(t) / (b / 2))
    east = np.rint(f.m_to_px(np.array([r_e - 20.0, 0.0]))).astype(int)
    west = np.rint(f.m_to_px(np.array([-(r_e - 20.0), 0.0]))).astype(int)
    assert e[east[1], east[0]] > e[west[1], west[0]] + 20.0
    assert e[west[1], west[0]] < -45.0
    # Walls elsewhere are near vertical: the north rim drops > 40 m within 3 m.
    north = f.m_to_px(np.array([0.0, 0.0]))
    col = round(north[0])
    prof = e[:, col]
    assert np.max(prof[:-3] - prof[3:]) > 40.0 or np.max(prof[3:] - prof[:-3]) > 40.0


def test_default_scene_viable_lz_fraction_calibrated(default_scene):
    s = default_scene
    assert s.frame.shape == (2560, 2560)
    frac = viable_lz_fraction(s)
    assert 0.55 <= frac <= 0.60, frac
