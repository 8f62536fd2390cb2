"""A small crater's lit far wall inside a larger lit part is kept by its core
(``planner.orbital.hazards.lit_cores``), and only a compact core that implies a steep wall."""

from __future__ import annotations

import numpy as np

from planner.orbital.hazards import HazardParams, detect_hazards
from planner.orbital.hazards.lit_cores import steep_lit_cores
from planner.orbital.hazards.mser import candidate_parts
from planner.orbital.hazards.steep import measure_parts
from planner.orbital.sun import brightness_of_tilt

PLAIN = 100.0


def _plain(seed: int = 0, shape: tuple[int, int] = (200, 200)) -> np.ndarray:
    return np.random.default_rng(seed).normal(PLAIN, 2.0, shape)


def _lit_slope_with_wall(wall: float) -> np.ndarray:
    """A 12 x 12 px lit slope at 1.3 times the plain with a 3 x 3 px wall of ``wall`` grey
    levels in it (a 3 m fresh crater's far wall merged with the slope by MSER)."""
    img = _plain()
    img[90:102, 90:102] = 1.3 * PLAIN + np.random.default_rng(1).normal(0, 2.0, (12, 12))
    img[95:98, 95:98] = wall
    return np.clip(img, 0, 255).astype(np.uint8)


def _params(elev_deg: float) -> HazardParams:
    return HazardParams(sun_elevation_deg=elev_deg, sun_azimuth_deg=270.0)


def test_steep_wall_inside_a_lit_slope_is_marked_and_the_slope_is_not():
    # Under a 20 deg sun a wall tilted 20 deg toward the sun is 1.75 times the plain: the
    # wall at 2.2 is steeper, the slope at 1.3 is not. The part test reads the whole part
    # (at the slope's level) and drops it; the core keeps the wall.
    assert 1.3 < float(brightness_of_tilt(np.array(20.0), 20.0)) < 2.2
    hm = detect_hazards(_lit_slope_with_wall(2.2 * PLAIN), 1.0, _params(20.0))
    assert hm.occupancy[95:98, 95:98].all()
    assert not hm.occupancy[90:93, 90:93].any() and not hm.occupancy[99:102, 99:102].any()
    # The same slope without the wall marks nothing: the slope alone is not a hazard.
    plain_slope = detect_hazards(_lit_slope_with_wall(1.3 * PLAIN), 1.0, _params(20.0))
    assert not plain_slope.occupancy[88:104, 88:104].any()


def _cores(img: np.ndarray, elev_deg: float) -> np.ndarray:
    p = _params(elev_deg)
    dark, bright, *_ = candidate_parts(img, 1.0, p)
    return steep_lit_cores(measure_parts(img, dark, bright, p, 270.0), bright, 1.0, p, elev_deg)


def test_a_large_bright_core_is_a_lit_slope_not_a_wall():
    # 10 x 10 px all at 2.2 times the plain: steep enough cell by cell, but 100 px is over
    # lone_bright_max_frac (12) discs of 2 m: a sunlit slope of the plain, left to the part test.
    img = _plain()
    img[90:100, 90:100] = 2.2 * PLAIN
    img = np.clip(img, 0, 255).astype(np.uint8)
    assert not _cores(img, 20.0).any()
    small = _plain()
    small[94:97, 94:97] = 2.2 * PLAIN
    assert _cores(np.clip(small, 0, 255).astype(np.uint8), 20.0)[94:97, 94:97].all()


def test_no_core_under_a_sun_too_low_for_the_image_to_show_a_steep_wall():
    # Under a 10 deg sun a 20 deg wall is 2.7 times the plain: an 8-bit image whose plain is
    # at 100 cannot show it (its ceiling, 255, is 2.55 times), so the rule keeps nothing and
    # the low-sun map is the part test's alone.
    assert float(brightness_of_tilt(np.array(20.0), 10.0)) > 255.0 / PLAIN
    assert not _cores(_lit_slope_with_wall(255.0), 10.0).any()


def test_no_core_under_a_sun_of_lit_core_max_sun_deg_or_more():
    # The spot that is a core under a 20 deg sun is left to the part test from 25 deg up,
    # where the plain's lit parts stay the size of their walls.
    img = _plain()
    img[94:97, 94:97] = 2.2 * PLAIN
    img = np.clip(img, 0, 255).astype(np.uint8)
    assert _cores(img, 20.0).any()
    assert HazardParams().lit_core_max_sun_deg == 25.0
    assert not _cores(img, 25.0).any() and not _cores(img, 30.0).any()
