"""Line-of-sight simplification: collision-free, never longer, endpoints kept, corners kept."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from planner.core.errors import InputError
from planner.search.astar import AStarPlanner
from planner.waypoints import segment_free, simplify


def segment_meets_cell(p0: tuple[int, int], p1: tuple[int, int], cell: tuple[int, int]) -> bool:
    """Exact (rational) test: does the segment p0-p1 meet the closed unit square of ``cell``?
    Liang-Barsky clipping, independent of the supercover walk under test."""
    t_lo, t_hi = Fraction(0), Fraction(1)
    half = Fraction(1, 2)
    for a0, a1, c in ((p0[0], p1[0], cell[0]), (p0[1], p1[1], cell[1])):
        lo, hi, d = c - half, c + half, a1 - a0
        if d == 0:
            if not lo <= a0 <= hi:
                return False
            continue
        ta, tb = (lo - a0) / Fraction(d), (hi - a0) / Fraction(d)
        t_lo, t_hi = max(t_lo, min(ta, tb)), min(t_hi, max(ta, tb))
    return t_lo <= t_hi


def brute_free(blocked: np.ndarray, p0: tuple[int, int], p1: tuple[int, int]) -> bool:
    r_lo, r_hi = sorted((p0[0], p1[0]))
    c_lo, c_hi = sorted((p0[1], p1[1]))
    sub = np.argwhere(blocked[r_lo:r_hi + 1, c_lo:c_hi + 1]) + np.array([r_lo, c_lo])
    return not any(segment_meets_cell(p0, p1, (int(r), int(c))) for r, c in sub)


def dense_free(blocked: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """Sample the segment every 0.005 cell, plus tiny offsets, and look up each cell."""
    n = max(2, int(np.hypot(*(b - a)) / 0.005))
    t = np.linspace(0.0, 1.0, n)[:, None]
    pts = a + t * (b - a)
    for off in ((0, 0), (1e-7, 1e-7), (-1e-7, 1e-7), (1e-7, -1e-7), (-1e-7, -1e-7)):
        idx = np.floor(pts + 0.5 + np.array(off)).astype(int)
        idx = np.clip(idx, 0, np.array(blocked.shape) - 1)
        if blocked[idx[:, 0], idx[:, 1]].any():
            return False
    return True


def test_segment_free_is_exact_supercover() -> None:
    rng = np.random.default_rng(0)
    for _ in range(400):
        rows, cols = (int(x) for x in rng.integers(1, 14, 2))
        blocked = rng.random((rows, cols)) < rng.uniform(0.02, 0.3)
        p0 = (int(rng.integers(rows)), int(rng.integers(cols)))
        p1 = (int(rng.integers(rows)), int(rng.integers(cols)))
        got = segment_free(blocked, *p0, *p1)
        assert got == brute_free(blocked, p0, p1), (blocked.astype(int), p0, p1)
        assert got == segment_free(blocked, *p1, *p0)


def test_segment_through_a_corner_checks_both_side_cells() -> None:
    blocked = np.zeros((2, 2), bool)
    blocked[0, 1] = True  # the diagonal (0,0)-(1,1) passes through its corner
    assert not segment_free(blocked, 0, 0, 1, 1)


def planned(seed: int, size: int = 60) -> tuple[np.ndarray, np.ndarray] | None:
    rng = np.random.default_rng(seed)
    blocked = np.zeros((size, size), bool)
    for _ in range(int(rng.integers(3, 25))):  # random discs
        r, c, rad = rng.integers(0, size), rng.integers(0, size), rng.uniform(1, 7)
        rr, cc = np.ogrid[:size, :size]
        blocked |= (rr - r) ** 2 + (cc - c) ** 2 <= rad**2
    blocked |= rng.random((size, size)) < 0.02  # and scattered single cells
    free = np.argwhere(~blocked)
    s, g = free[rng.choice(len(free), 2, replace=False)]
    cost = np.where(blocked, np.inf, 1.0).astype(np.float32)
    res = AStarPlanner(cost, 1.0).plan(s, g)
    return (res.path, blocked) if res.found else None


@pytest.mark.parametrize("seed", range(60))
def test_polyline_is_collision_free_and_not_longer(seed: int) -> None:
    case = planned(seed)
    if case is None:
        pytest.skip("no path in this random map")
    path, blocked = case
    mpp = 0.7
    w = simplify(path, blocked, mpp)
    assert np.array_equal(w.polyline[0], path[0]) and np.array_equal(w.polyline[-1], path[-1])
    assert np.array_equal(w.polyline, path[w.indices].astype(float))
    assert np.all(np.diff(w.indices) > 0)
    for a, b in zip(w.polyline[:-1], w.polyline[1:], strict=True):
        p0 = (int(a[0]), int(a[1]))
        p1 = (int(b[0]), int(b[1]))
        assert brute_free(blocked, p0, p1), (p0, p1)
        assert dense_free(blocked, a, b), (p0, p1)
    steps = np.abs(np.diff(path, axis=0))
    staircase = (np.sum(steps.max(1) == 1) - np.sum(steps.min(1) == 1)
                 + math.sqrt(2) * np.sum(steps.min(1) == 1)) * mpp
    assert w.grid_length_m == pytest.approx(staircase, rel=1e-12)
    seg = np.diff(w.polyline, axis=0)
    assert w.polyline_length_m == pytest.approx(np.hypot(seg[:, 0], seg[:, 1]).sum() * mpp)
    assert w.polyline_length_m <= w.grid_length_m + 1e-9


def test_farthest_visible_is_chosen() -> None:
    # From each kept waypoint no later path cell beyond the next waypoint is visible.
    for seed in range(20):
        case = planned(seed)
        if case is None:
            continue
        path, blocked = case
        w = simplify(path, blocked, 1.0)
        for i, j in zip(w.indices[:-1], w.indices[1:], strict=True):
            for k in range(j + 1, len(path)):
                assert not segment_free(blocked, *path[i], *path[k])


def test_straight_free_corridor_collapses_to_two_points() -> None:
    blocked = np.ones((9, 40), bool)
    blocked[3:6, :] = False  # a corridor three cells wide
    cost = np.where(blocked, np.inf, 1.0).astype(np.float32)
    path = AStarPlanner(cost, 1.0).plan((4, 1), (4, 38)).path
    w = simplify(path, blocked, 2.0)
    assert w.polyline.tolist() == [[4.0, 1.0], [4.0, 38.0]]
    assert w.polyline_length_m == pytest.approx(74.0) == w.grid_length_m


def test_l_shaped_corridor_keeps_its_corner() -> None:
    blocked = np.ones((30, 30), bool)
    blocked[2:5, 2:28] = False  # east-west leg, rows 2-4
    blocked[2:28, 23:26] = False  # north-south leg, cols 23-25
    cost = np.where(blocked, np.inf, 1.0).astype(np.float32)
    path = AStarPlanner(cost, 1.0).plan((3, 3), (26, 24)).path
    w = simplify(path, blocked, 1.0)
    assert len(w.polyline) >= 3
    # An interior waypoint lies in the corner square where the two legs meet.
    inner = w.polyline[1:-1]
    assert np.any((inner[:, 0] >= 2) & (inner[:, 0] <= 4) & (inner[:, 1] >= 23)
                  & (inner[:, 1] <= 25))
    assert w.polyline_length_m < w.grid_length_m


def test_blocked_path_cells_are_followed_cell_by_cell() -> None:
    blocked = np.zeros((3, 7), bool)
    blocked[1, 3] = True
    path = np.array([[1, c] for c in range(7)])
    w = simplify(path, blocked, 1.0)
    # Nothing sees past the blocked cell, and from it nothing is visible but the next cell.
    assert w.indices.tolist() == [0, 2, 3, 4, 6]


def test_single_cell_path() -> None:
    w = simplify(np.array([[2, 2]]), np.zeros((5, 5), bool), 1.0)
    assert w.polyline.tolist() == [[2.0, 2.0]] and w.grid_length_m == 0.0
    assert w.polyline_length_m == 0.0


@pytest.mark.parametrize("path", [
    np.zeros((0, 2), int),
    np.array([[0, 0], [0, 2]]),  # a jump
    np.array([[0, 4], [0, 5]]),  # off the mask
    np.array([[0.0, 0.0]]),
])
def test_bad_path_is_input_error(path: np.ndarray) -> None:
    blocked = np.zeros((5, 5), bool)
    blocked[1, 2] = True
    with pytest.raises(InputError):
        simplify(path, blocked, 1.0)


def test_segment_cost_integrates_cost_per_cell_length() -> None:
    from planner.waypoints import segment_cost

    rng = np.random.default_rng(1)
    cost = rng.uniform(1.0, 5.0, (12, 12)).astype(np.float32)
    for _ in range(50):
        r0, c0, r1, c1 = (int(v) for v in rng.integers(0, 12, 4))
        # Brute force: sample the segment finely and look up the cell under each sample.
        n = 20000
        t = (np.arange(n) + 0.5) / n
        rr = np.floor(r0 + t * (r1 - r0) + 0.5).astype(int)
        cc = np.floor(c0 + t * (c1 - c0) + 0.5).astype(int)
        brute = float(cost[rr, cc].astype(np.float64).mean()) * math.hypot(r1 - r0, c1 - c0)
        assert segment_cost(cost, r0, c0, r1, c1) == pytest.approx(brute, rel=2e-3, abs=1e-9)
    assert segment_cost(np.ones((3, 5), np.float32), 1, 0, 1, 4) == pytest.approx(4.0)


def test_with_costs_a_shortcut_never_cuts_through_what_the_path_went_round() -> None:
    cost = np.ones((21, 41), np.float32)
    cost[5:16, 15:26] = 20.0  # a costly patch (steep ground), passable
    blocked = ~np.isfinite(cost)
    path = AStarPlanner(cost, 1.0).plan((10, 2), (10, 38)).path
    assert cost[path[:, 0], path[:, 1]].max() == 1.0  # the grid path goes round it
    free_only = simplify(path, blocked, 1.0)
    assert free_only.polyline.tolist() == [[10.0, 2.0], [10.0, 38.0]]  # straight through
    w = simplify(path, blocked, 1.0, cost)
    for a, b in zip(w.polyline[:-1], w.polyline[1:], strict=True):
        n = max(2, int(np.hypot(*(b - a)) / 0.01))
        pts = np.floor(a + np.linspace(0, 1, n)[:, None] * (b - a) + 0.5).astype(int)
        assert cost[pts[:, 0], pts[:, 1]].max() == 1.0, (a, b)
    assert w.polyline_length_m <= w.grid_length_m + 1e-9
    assert w.polyline_length_m < w.grid_length_m  # it still straightens what it can
    # On a uniform map the cost rule changes nothing.
    ones = np.ones((21, 41), np.float32)
    p2 = AStarPlanner(ones, 1.0).plan((3, 2), (17, 38)).path
    a = simplify(p2, np.zeros_like(blocked), 1.0)
    b = simplify(p2, np.zeros_like(blocked), 1.0, ones)
    assert a.polyline_length_m == pytest.approx(b.polyline_length_m)
