"""The target pit: found on drawn images and on generated scenes; rim ring; bad input."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from planner.core.errors import InputError
from planner.orbital.pit import Pit, find_pit, pit_from_mask


def _sun(az_deg: float) -> np.ndarray:
    a = np.deg2rad(az_deg)
    return np.array([np.sin(a), -np.cos(a)])


def draw_pit_scene(shape=(600, 600), pits=((310.0, 290.0, 110.0),), az=270.0,
                   shadow_frac=1.0, wall_px=0, seed=0, n_craters=60):
    """Grey noisy plain with small shadowed craters and vertical-walled pits (col, row, d_px):
    the shadow is the lune of the pit not covered by the pit shifted ``shadow_frac * d``
    away from the sun (1 = floor all in shadow); ``wall_px`` draws a lit far wall."""
    rng = np.random.default_rng(seed)
    img = np.full(shape, 128.0)
    rr, cc = np.mgrid[0:shape[0], 0:shape[1]]
    s = _sun(az)
    for x, y, d in zip(rng.uniform(20, shape[1] - 20, n_craters),
                       rng.uniform(20, shape[0] - 20, n_craters), rng.uniform(2, 20, n_craters),
                       strict=True):
        r = d / 2
        inside = (cc - x) ** 2 + (rr - y) ** 2 <= r * r
        lit = (cc - (x - s[0] * 0.9 * r)) ** 2 + (rr - (y - s[1] * 0.9 * r)) ** 2 <= r * r
        img[inside & ~lit] = 35
    truth = np.zeros(shape, bool)
    for x, y, d in pits:
        r = d / 2
        inside = (cc - x) ** 2 + (rr - y) ** 2 <= r * r
        shift = shadow_frac * d
        lit = (cc - (x - s[0] * shift)) ** 2 + (rr - (y - s[1] * shift)) ** 2 <= r * r
        img[inside] = 128
        img[inside & ~lit] = 10
        if wall_px:
            inner = (cc - x) ** 2 + (rr - y) ** 2 <= (r - wall_px) ** 2
            img[inside & ~inner & lit & (((cc - x) * s[0] + (rr - y) * s[1]) < 0)] = 230
        truth |= inside
    img = cv2.GaussianBlur(img, (0, 0), 0.7) + rng.normal(0, 4, shape)
    return np.clip(img, 0, 255).astype(np.uint8), truth


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


def check_rim(pit: Pit) -> None:
    """The rim is a closed 8-connected ring of cells just outside the mask."""
    m = pit.mask
    ring = np.zeros_like(m)
    ring[pit.rim_px[:, 1], pit.rim_px[:, 0]] = True
    assert not (ring & m).any()
    # Every rim cell touches the pit (8-neighbourhood)...
    touch = cv2.dilate(m.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    assert touch[ring].all()
    # ...the ring is one 8-connected piece...
    n, _ = cv2.connectedComponents(ring.astype(np.uint8), connectivity=8)
    assert n == 2
    # ...and closed: from the image border, the pit cannot be reached without crossing it
    # (flood fill of the free cells, 4-connected, from a corner).
    free = (~ring & ~m).astype(np.uint8)
    flood = free.copy()
    cv2.floodFill(flood, None, (0, 0), 2, flags=4)
    outside = flood == 2
    assert not (cv2.dilate(outside.astype(np.uint8), np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]],
                                                              np.uint8)).astype(bool) & m).any()


@pytest.mark.parametrize("shadow_frac, wall_px", [(1.0, 0), (0.5, 0), (0.3, 3), (0.15, 3)])
def test_auto_finds_pit_low_and_high_sun(shadow_frac, wall_px):
    # 1.0: the floor all in shadow (low sun); 0.15-0.5: a lune on the sun-side wall with a lit
    # floor that looks like the plain (high sun): the circle through the lune's rim.
    img, truth = draw_pit_scene(shadow_frac=shadow_frac, wall_px=wall_px)
    pit = find_pit(img, 1.0)
    assert iou(pit.mask, truth) >= 0.8, (iou(pit.mask, truth), pit.method)
    assert np.hypot(pit.center_px[0] - 310, pit.center_px[1] - 290) < 8
    assert pit.equivalent_diameter_m == pytest.approx(110, rel=0.12)
    check_rim(pit)
    assert pit.outline_px.shape[1] == 2 and len(pit.outline_px) > 50


def test_mpp_scales_size():
    img, _ = draw_pit_scene()
    pit = find_pit(img, 0.5)
    assert pit.equivalent_diameter_m == pytest.approx(55, rel=0.12)
    # At 5 m/px the same 110-px region is 550 m wide: over the 300 m pit limit.
    lone, _ = draw_pit_scene(n_craters=0)
    with pytest.raises(InputError, match="--pit-center"):
        find_pit(lone, 5.0)


def test_given_centre_picks_that_pit():
    img, truth = draw_pit_scene(pits=((300.0, 300.0, 100.0), (120.0, 110.0, 70.0)))
    second = np.zeros_like(truth)
    cv2.circle(second.view(np.uint8), (120, 110), 35, 1, -1)
    auto = find_pit(img, 1.0)
    assert np.hypot(auto.center_px[0] - 300, auto.center_px[1] - 300) < 8  # nearest the centre
    pit = find_pit(img, 1.0, center_px=(125.0, 100.0))
    assert np.hypot(pit.center_px[0] - 120, pit.center_px[1] - 110) < 6
    assert iou(pit.mask, second) >= 0.8
    check_rim(pit)


def test_no_pit_and_bad_centre():
    rng = np.random.default_rng(0)
    flat = np.clip(rng.normal(128, 4, (300, 300)), 0, 255).astype(np.uint8)
    with pytest.raises(InputError, match="give --pit-center"):
        find_pit(flat, 1.0)
    img, _ = draw_pit_scene()
    with pytest.raises(InputError, match="outside"):
        find_pit(img, 1.0, center_px=(700.0, 10.0))
    with pytest.raises(InputError, match="no pit found at"):
        find_pit(img, 1.0, center_px=(40.0, 560.0))  # plain, far from the pit
    with pytest.raises(InputError,
                       match=r"pixel scale mpp must be a finite number > 0 m"):
        find_pit(img, 0.0)
    with pytest.raises(InputError, match=r"image must be a 2-D grayscale array, got shap"):
        find_pit(img[None], 1.0)


def test_pit_from_mask():
    m = np.zeros((50, 50), bool)
    cv2.circle(m.view(np.uint8), (25, 25), 10, 1, -1)
    pit = pit_from_mask(m, 2.0)
    assert pit.center_px == pytest.approx((25.0, 25.0))
    assert pit.equivalent_diameter_m == pytest.approx(2 * np.sqrt(m.sum() / np.pi) * 2.0)
    check_rim(pit)
    with pytest.raises(InputError,
                       match=r"pit mask must be a non-empty 2-D boolean arra"):
        pit_from_mask(np.zeros((5, 5), bool), 1.0)


def _scene_or_skip():
    from sim.scene import SceneParams, generate_scene, render_orbital
    return SceneParams, generate_scene, render_orbital


@pytest.mark.parametrize("seed", [0, 1])
def test_pit_matches_truth_on_generated_scene(seed):
    SceneParams, generate_scene, render_orbital = _scene_or_skip()
    scene = generate_scene(SceneParams(seed=seed, extent_m=512.0))
    truth = np.zeros(scene.frame.shape, np.uint8)
    cv2.fillPoly(truth, [np.round(scene.pit.outline_px).astype(np.int32)], 1)
    truth = truth.astype(bool)
    for elevation in (10.0, 30.0, 60.0):
        # The renderer's default azimuth (a morning sun at Lacus Mortis, ESE).
        image = render_orbital(scene, sun_elevation_deg=elevation)
        pit = find_pit(image, scene.frame.mpp)
        score = iou(pit.mask, truth)
        print(f"\nseed {seed} sun {elevation:.0f} deg: pit IoU {score:.3f} ({pit.method})")
        assert score >= 0.7, (elevation, score, pit.method)
        check_rim(pit)
