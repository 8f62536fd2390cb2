"""Multi-source distance field against the Dijkstra reference and A*."""

from __future__ import annotations

import math

import numpy as np
import pytest

import planner.search.field as field_mod
from planner.core.errors import InputError
from planner.search.astar import AStarPlanner
from planner.search.dijkstra import dijkstra, path_cost
from planner.search.field import distance_field


def random_case(seed: int) -> tuple[np.ndarray, float, np.ndarray]:
    rng = np.random.default_rng(seed)
    rows, cols = (int(x) for x in rng.integers(1, 35, 2))
    c = np.where(rng.random((rows, cols)) < 0.4, 1.0, rng.uniform(1.0, 4.0, (rows, cols)))
    c[rng.random((rows, cols)) < rng.uniform(0, 0.4)] = np.inf
    k = int(rng.integers(1, 7))
    # Some sources fall off the grid or on obstacles, some repeat.
    src = np.stack([rng.integers(-1, rows + 1, k), rng.integers(-1, cols + 1, k)], axis=1)
    if k > 2:
        src[-1] = src[0]
    return c.astype(np.float32), float(rng.uniform(0.1, 5.0)), src


@pytest.mark.parametrize("seed", range(40))
@pytest.mark.parametrize("heap_slots", [1 << 16, 8])  # 8 forces the grow-and-resume path
def test_field_matches_min_over_sources(seed: int, heap_slots: int,
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(field_mod, "_HEAP_SLOTS", heap_slots)
    cost, mpp, src = random_case(seed)
    f = distance_field(cost, mpp, src)
    per_source = np.stack([dijkstra(cost, mpp, (int(r), int(c))) for r, c in src])
    best = per_source.min(axis=0)
    reach = np.isfinite(best)
    assert np.array_equal(np.isfinite(f.dist_m), reach)
    np.testing.assert_allclose(f.dist_m[reach], best[reach], rtol=1e-9, atol=1e-12)
    assert np.all(f.source_index[~reach] == -1) and np.all(f.next_hop[~reach] == -1)

    rows = cost.shape[0]
    for r, c in zip(*np.nonzero(reach), strict=True):
        i = int(f.source_index[r, c])
        # The source it names is a nearest one ...
        assert per_source[i, r, c] == pytest.approx(best[r, c], rel=1e-9, abs=1e-12)
        path = f.path_from((r, c))
        # ... and the parent walk leads there along a valid path costing dist_m.
        assert tuple(path[0]) == (r, c) and tuple(path[-1]) == tuple(src[i])
        assert path_cost(cost, mpp, path) == pytest.approx(f.dist_m[r, c], rel=1e-9,
                                                           abs=1e-12)
    for r, c in zip(*np.nonzero(~reach), strict=True):
        assert f.path_from((r, c)) is None
    assert f.path_from((rows, 0)) is None


def test_field_equals_astar_to_nearest_goal() -> None:
    rng = np.random.default_rng(3)
    cost = np.where(rng.random((80, 90)) < 0.15, np.inf, 1.0).astype(np.float32)
    goals = np.argwhere(np.isfinite(cost))[rng.choice(int(np.isfinite(cost).sum()), 12)]
    f = distance_field(cost, 1.5, goals)
    planner = AStarPlanner(cost, 1.5)
    for start in np.argwhere(np.isfinite(cost))[::97]:
        costs = [planner.plan(start, g).cost_m for g in goals]
        assert f.dist_m[tuple(start)] == pytest.approx(min(costs), rel=1e-9)
        if math.isfinite(min(costs)):
            assert costs[f.source_index[tuple(start)]] == pytest.approx(min(costs), rel=1e-9)


def test_sources_are_zero_and_ring_field_is_symmetric() -> None:
    cost = np.ones((41, 41), np.float32)
    th = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    src = np.rint(np.stack([20 + 8 * np.sin(th), 20 + 8 * np.cos(th)], 1)).astype(np.int64)
    f = distance_field(cost, 1.0, src)
    assert np.all(f.dist_m[src[:, 0], src[:, 1]] == 0.0)
    np.testing.assert_allclose(f.dist_m, f.dist_m.T, rtol=1e-12)
    np.testing.assert_allclose(f.dist_m, f.dist_m[::-1, ::-1], rtol=1e-12)
    assert f.path_from(tuple(src[5])).tolist() == [src[5].tolist()]


def test_no_valid_source_gives_unreachable_field() -> None:
    cost = np.ones((5, 5), np.float32)
    cost[2, 2] = np.inf
    f = distance_field(cost, 1.0, np.array([[2, 2], [9, 9]]))
    assert np.all(np.isinf(f.dist_m)) and np.all(f.source_index == -1)


@pytest.mark.parametrize("src", [np.zeros((3,), int), np.zeros((2, 3), int),
                                 np.zeros((2, 2), float)])
def test_bad_sources_are_input_error(src: np.ndarray) -> None:
    with pytest.raises(InputError, match=r"field sources must be a \(k, 2\) integer array"):
        distance_field(np.ones((4, 4), np.float32), 1.0, src)


@pytest.mark.parametrize("seed", range(40))
@pytest.mark.parametrize("heap_slots", [1 << 16, 8])
def test_bounded_field_equals_the_full_one_at_its_targets(seed: int, heap_slots: int,
                                                          monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    """Stopping once every reachable target is final gives, at each target and on its path,
    the very values (dist, source, next hop) of the full search: bit for bit, ties included."""
    monkeypatch.setattr(field_mod, "_HEAP_SLOTS", heap_slots)
    cost, mpp, src = random_case(seed)
    rng = np.random.default_rng(1000 + seed)
    rows, cols = cost.shape
    k = int(rng.integers(0, 12))
    # Some targets off the grid, on obstacles, unreachable or repeated.
    tgt = np.stack([rng.integers(-1, rows + 1, k), rng.integers(-1, cols + 1, k)], axis=1)
    full = distance_field(cost, mpp, src)
    part = distance_field(cost, mpp, src, targets_rc=tgt)
    for r, c in tgt:
        if not (0 <= r < rows and 0 <= c < cols):
            continue
        assert part.dist_m[r, c] == full.dist_m[r, c] or (
            np.isinf(part.dist_m[r, c]) and np.isinf(full.dist_m[r, c]))
        assert part.source_index[r, c] == full.source_index[r, c]
        assert part.next_hop[r, c] == full.next_hop[r, c]
        a, b = full.path_from((r, c)), part.path_from((r, c))
        assert (a is None and b is None) or np.array_equal(a, b)
    # Every cell the bounded search finalised before stopping holds its full-search value.
    done = np.isfinite(part.dist_m) & (part.dist_m <= max(
        [part.dist_m[r, c] for r, c in tgt if 0 <= r < rows and 0 <= c < cols
         and np.isfinite(part.dist_m[r, c])], default=-1.0))
    assert np.array_equal(part.dist_m[done], full.dist_m[done])


def test_bounded_field_stops_early_and_skips_unreachable_targets() -> None:
    """A target near the source stops the search early; one walled off from every source
    (4-connected: a diagonal squeeze is not a way through) does not make it run to the end."""
    cost = np.ones((40, 40), dtype=np.float32)
    cost[:, 30] = np.inf
    cost[20, 31] = np.inf
    cost[19, 30] = 1.0  # a gap in the wall ...
    cost[18, 31] = np.inf  # ... closed off beyond it except through a diagonal squeeze
    cost[19, 32] = np.inf
    cost[20, 32] = 1.0
    src = np.array([[0, 0]])
    full = distance_field(cost, 1.0, src)
    part = distance_field(cost, 1.0, src, targets_rc=np.array([[2, 2], [30, 35]]))
    assert part.dist_m[2, 2] == full.dist_m[2, 2]
    assert np.isinf(full.dist_m[30, 35]) and np.isinf(part.dist_m[30, 35])
    assert np.isfinite(part.dist_m).sum() < np.isfinite(full.dist_m).sum() // 4
