"""Hazard detection's memory work left the map alone, and a kept shadow's mark is its shape."""

from __future__ import annotations

import hashlib

import cv2
import numpy as np

from planner.orbital.hazards import HazardParams, detect_hazards
from planner.orbital.hazards.shape import trim_to_shadows
from planner.orbital.hazards.steep import background, measure_parts

# The default scene's hazard mask (seed 0, sun 30 deg at 125 deg, the pit excluded) made
# before the memory work (commit 8798dd3): packed bits, SHA-256; 72,761 cells.
DEFAULT_MASK_SHA256 = "8549e098292434239ee24aad96f6f58842be9bfa970c4971b96f9f13c1a1c0ef"


def _background_reference(img, free, sigma_px):
    """``background`` as it was written before it worked in place."""
    w = free.astype(np.float32)
    v = np.where(free, img, 0).astype(np.float32)
    out = None
    rows, cols = img.shape
    for s in (sigma_px, 4.0 * sigma_px):
        f = max(1, int(s // 3))
        small = (max(1, cols // f), max(1, rows // f))
        num, den = (cv2.resize(cv2.GaussianBlur(cv2.resize(a, small, interpolation=cv2.INTER_AREA),
                                                (0, 0), s / f), (cols, rows),
                               interpolation=cv2.INTER_LINEAR) for a in (v, w))
        est = num / np.maximum(den, 1e-6)
        if out is None:
            out, weak = est, den < 0.05
        else:
            out = np.where(weak, est, out)
            weak &= den < 0.05
    if weak.any():
        out[weak] = float(img[free].mean()) if free.any() else float(img.mean())
    return out


def test_background_in_place_equals_the_reference():
    rng = np.random.default_rng(1)
    img = rng.uniform(0, 255, (300, 420)).astype(np.float32)
    free = np.ones(img.shape, bool)
    free[100:220, 150:300] = False  # a hole wider than the first scale sees
    free &= rng.random(img.shape) > 0.3
    assert np.array_equal(background(img, free, 12.0), _background_reference(img, free, 12.0))


def test_polarities_in_turn_or_at_once_give_one_map():
    rng = np.random.default_rng(2)
    img = np.clip(rng.normal(120, 3, (400, 400)), 0, 255)
    for x, y, r in ((100, 100, 8), (300, 120, 12), (200, 300, 6)):
        cv2.circle(img, (x, y), r, 20, -1)
        cv2.circle(img, (x + r, y), r // 2, 200, -1)
    img = img.astype(np.uint8)
    at_once = detect_hazards(img, 1.0, HazardParams(mser_concurrent_max_px=10**9))
    in_turn = detect_hazards(img, 1.0, HazardParams(mser_concurrent_max_px=0))
    assert at_once.occupancy.any()
    assert np.array_equal(at_once.occupancy, in_turn.occupancy)


def test_default_scene_mask_unchanged():
    from sim.scene import SceneParams, generate_scene, render_orbital

    scene = generate_scene(SceneParams(seed=0))
    pit = np.zeros(scene.frame.shape, np.uint8)
    cv2.fillPoly(pit, [np.round(scene.pit.outline_px).astype(np.int32)], 1)
    image = render_orbital(scene, sun_elevation_deg=30.0, sun_azimuth_deg=125.0)
    hm = detect_hazards(image, scene.frame.mpp, HazardParams(sun_elevation_deg=30.0),
                        exclude=pit.astype(bool))
    digest = hashlib.sha256(np.packbits(hm.occupancy).tobytes()).hexdigest()
    assert (int(hm.occupancy.sum()), digest) == (72761, DEFAULT_MASK_SHA256)


def test_a_shadowed_part_is_cut_to_its_shadow():
    """A dark part spreading from a shadow over a dim apron keeps the shadow and the cells
    within shadow_reach_px of it; a dark part with no shadow keeps all of its cells."""
    rng = np.random.default_rng(0)
    img = np.clip(rng.normal(120.0, 2.0, (160, 160)), 0, 255)
    rr, cc = np.mgrid[0:160, 0:160]
    r1 = np.hypot(cc - 50.0, rr - 50.0)
    r2 = np.hypot(cc - 115.0, rr - 115.0)
    img[r1 <= 18] = 80.0  # the apron
    img[r1 <= 6] = 8.0  # the shadow in it
    img[r2 <= 10] = 80.0  # a dim, unshadowed part
    img8 = img.astype(np.uint8)
    dark = (r1 <= 18) | (r2 <= 10)
    bright = np.zeros_like(dark)
    p = HazardParams()
    m = measure_parts(img8, dark, bright, p, 125.0)
    shadow = (m.slab > 0) & dark
    assert shadow[r1 <= 5].all()
    kd, kb = trim_to_shadows(m, dark, bright, p, np.zeros(len(m.bright_area), bool))
    dist = cv2.distanceTransform(np.where(shadow, 0, 255).astype(np.uint8), cv2.DIST_L2, 3)
    first = r1 <= 18
    assert kd[shadow].all() and not kd[first & (dist > p.shadow_reach_px)].any()
    assert kd[first].sum() < 0.5 * first.sum()
    assert kd[r2 <= 10].all() and not kb.any()
