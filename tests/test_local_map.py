"""The local map: a 0.3 m step is a hazard and a 0.1 m one is not; slopes are measured over
the footprint and a slope over the limit is too steep (and is no step); a rock stands out of
its ground; unseen cells are unknown, not free; small holes between sensed ground are filled,
holes next to a hazard are not; the rolling window keeps what it held; new hazards are
reported once."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.core.errors import InputError
from planner.onboard.local_map import LocalMap, LocalMapConfig

RNG = np.random.default_rng(0)


def _points(f, n: int = 30_000, ext: float = 5.0, rng: np.random.Generator = RNG) -> np.ndarray:
    x, y = rng.uniform(-ext, ext, n), rng.uniform(-ext, ext, n)
    return np.stack([x, y, f(x, y)], axis=1)


def _filled(f, **kw) -> LocalMap:
    m = LocalMap(LocalMapConfig(**kw))
    m.add_points(_points(f))
    return m


def _cells_near(m: LocalMap, x: float, y: float, r: float) -> np.ndarray:
    rc = np.argwhere(np.ones((m.n, m.n), bool))
    xy = m.frame.rc_to_xy(rc)
    return (np.hypot(xy[:, 0] - x, xy[:, 1] - y) <= r).reshape(m.n, m.n)


@pytest.mark.parametrize("height, hazard", [(0.3, True), (0.1, False)])
def test_a_step_above_clearance_is_a_hazard_and_a_small_one_is_not(height, hazard):
    """A ledge across the map (x > 0.5 m is ``height`` higher): 0.3 m (above the 0.18 m
    clearance) makes obstacles along the ledge and nowhere else; 0.1 m makes none."""
    m = _filled(lambda x, y: np.where(x > 0.5, height, 0.0))
    assert m.obstacle.any() == hazard
    if hazard:
        xy = m.frame.rc_to_xy(np.argwhere(m.obstacle))
        inner = np.abs(xy[:, 1]) < 4.0  # away from the window's sampled edge
        assert np.all(np.abs(xy[inner, 0] - 0.5) < 0.75)
        # Both sides of the ledge, along its whole length.
        ys = np.unique(np.round(xy[inner & (xy[:, 0] > 0.5), 1], 1))
        assert len(ys) > 30
    assert not m.too_steep.any()


def test_slope_over_the_footprint_and_the_limit():
    for deg in (8.0, 15.0, 25.0):
        g = math.tan(math.radians(deg))
        m = _filled(lambda x, y, g=g: g * (0.6 * x + 0.8 * y))
        inner = _cells_near(m, 0.0, 0.0, 3.0)
        assert np.nanmedian(m.slope_deg[inner]) == pytest.approx(deg, abs=0.3)
        assert np.nanmax(m.rough_m[inner]) < 0.03  # the cells' lowest points, not a step
        assert not m.obstacle.any()  # a plane is no step, however steep
        assert m.too_steep[inner].all() == (deg > 20.0)
        assert not m.too_steep[inner].any() or deg > 20.0


def test_a_rock_stands_out_of_its_ground_on_a_slope():
    """A 0.36 m rock, 0.18 m tall (just over the clearance), on a 12 deg slope: the cells on
    its top are obstacles, the ground around it is not, and the slope under it is still the
    ground's (the obstacle is left out of the plane)."""
    g = math.tan(math.radians(12.0))

    def f(x, y):
        r = np.hypot(x - 1.0, y - 1.0)
        return g * x + np.where(r < 0.18, 0.18 * np.sqrt(np.clip(1 - (r / 0.18) ** 2, 0, 1)),
                                0.0)

    m = _filled(f)
    xy = m.frame.rc_to_xy(np.argwhere(m.obstacle))
    assert len(xy) >= 1 and np.all(np.hypot(xy[:, 0] - 1.0, xy[:, 1] - 1.0) < 0.3)
    near = _cells_near(m, 1.0, 1.0, 0.8)
    assert np.nanmedian(m.slope_deg[near]) == pytest.approx(12.0, abs=1.5)


def test_unseen_cells_are_unknown_not_free():
    """Points only in the east half: the west half is unknown; nothing there is an obstacle
    or too steep, yet nothing there is known either."""
    m = LocalMap()
    p = _points(lambda x, y: 0.0 * x)
    m.add_points(p[p[:, 0] > 0.0])
    xy = m.frame.rc_to_xy(np.argwhere(np.ones((m.n, m.n), bool))).reshape(m.n, m.n, 2)
    west = xy[..., 0] < -0.5
    assert not m.known[west].any() and not m.obstacle[west].any()
    east = (xy[..., 0] > 0.5) & (np.abs(xy[..., 0]) < 4.5) & (np.abs(xy[..., 1]) < 4.5)
    assert m.known[east].all()


def test_holes_are_filled_only_between_sensed_hazard_free_ground():
    m = LocalMap()
    p = _points(lambda x, y: 0.0 * x)
    hole = m.frame.rc_to_xy(np.array([10, 12]))
    far = np.hypot(p[:, 0] - hole[0], p[:, 1] - hole[1]) > 0.15
    m.add_points(p[far])
    r, c = 10, 12
    assert not m.sensed[r, c] and m.known[r, c]
    # A hole beside a rock is not filled: what is next to an obstacle may be more of it.
    m2 = LocalMap()
    q = p[far].copy()
    rock = m2.frame.rc_to_xy(np.array([10, 13]))
    on = np.hypot(q[:, 0] - rock[0], q[:, 1] - rock[1]) < 0.1
    q[on, 2] = 0.4
    m2.add_points(q)
    assert m2.obstacle[10, 13] and not m2.known[10, 12]


def test_traversed_cells_are_known_and_never_block():
    m = LocalMap()
    m.mark_traversed(0.3, -0.2, 0.4, 0.5, 0.48)
    body = np.array([[math.cos(0.4), math.sin(0.4)], [-math.sin(0.4), math.cos(0.4)]])

    def local(mask: np.ndarray) -> np.ndarray:
        return (m.frame.rc_to_xy(np.argwhere(mask)) - [0.3, -0.2]) @ body.T

    under, known = local(m.traversed), local(m.known)
    # Traversed: centres under the chassis; known: within half a cell of it as well.
    assert np.all(np.abs(under[:, 0]) <= 0.5 + 1e-9) and np.all(np.abs(under[:, 1]) <= 0.48 + 1e-9)
    assert len(under) == pytest.approx(1.0 * 0.96 / 0.04, rel=0.15)
    assert np.all(np.abs(known[:, 0]) <= 0.6 + 1e-9) and np.all(np.abs(known[:, 1]) <= 0.58 + 1e-9)
    assert len(known) > len(under)
    # A step sensed where the rover stands is an obstacle, but not one blocking it.
    m.add_points(np.array([[0.3, -0.2, 0.5], [0.3, -0.2, 0.0]]))
    r, c = m.cell_of((0.3, -0.2))
    assert m.traversed[r, c] and not m.blocking[r, c]


def test_rolling_window_keeps_what_it_held():
    m = LocalMap()
    p = _points(lambda x, y: np.where(np.hypot(x - 2.0, y - 1.0) < 0.2, 0.4, 0.0))
    m.add_points(p)
    before = m.frame.rc_to_xy(np.argwhere(m.obstacle))
    assert len(before)
    assert not m.recentre((0.5, 0.5))  # within recentre_m: stays
    assert m.recentre((3.1, 2.3))
    after = m.frame.rc_to_xy(np.argwhere(m.obstacle))
    np.testing.assert_allclose(np.sort(after, axis=0), np.sort(before, axis=0), atol=1e-9)
    cx, cy = m.frame.center_xy_m
    assert abs(cx - 3.1) <= 0.1 + 1e-9 and abs(cy - 2.3) <= 0.1 + 1e-9
    assert cx / 0.2 == pytest.approx(round(cx / 0.2)) and cy / 0.2 == pytest.approx(round(cy / 0.2))
    # Cells that came in at the far side are unknown.
    assert not m.known[:, -5:].any()


def test_new_obstacles_are_reported_once_and_steep_ground_is_sampled():
    m = _filled(lambda x, y: np.where(x > 0.5, 0.3, 0.0))
    first = m.new_obstacles()
    assert len(first) == m.obstacle.sum() > 0
    assert len(m.new_obstacles()) == 0
    g = math.tan(math.radians(30.0))
    s = _filled(lambda x, y: np.where(x > 0.0, g * x, 0.0))
    got = s.too_steep_at(np.array([[2.0, 0.0], [-2.0, 0.0], [50.0, 0.0]]))
    assert got.tolist() == [True, False, False]


def test_bad_config_and_points():
    with pytest.raises(InputError):
        LocalMapConfig(cell_m=0.0)
    with pytest.raises(InputError):
        LocalMapConfig(window_m=0.1)
    with pytest.raises(InputError):
        LocalMap().add_points(np.zeros((3, 2)))
    assert LocalMap().add_points(np.full((4, 3), np.nan)) is None
