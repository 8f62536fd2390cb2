"""A* against the plain Dijkstra reference, path validity, buffer reuse, unreachable cases."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.core.errors import InputError
from planner.search._kernels import DC, DR, move_mask, pad_costmap
from planner.search.astar import AStarPlanner, astar
from planner.search.dijkstra import dijkstra, move_cost, path_cost


def random_costmap(rng: np.random.Generator, rows: int, cols: int,
                   obstacle_p: float) -> np.ndarray:
    """Costs >= 1 (a third exactly 1, the rest up to 5), some cells impassable."""
    c = np.where(rng.random((rows, cols)) < 0.33, 1.0, rng.uniform(1.0, 5.0, (rows, cols)))
    c[rng.random((rows, cols)) < obstacle_p] = np.inf
    return c.astype(np.float32)


def assert_valid_path(costmap: np.ndarray, mpp: float, path: np.ndarray,
                      start: tuple[int, int], goal: tuple[int, int], cost_m: float) -> None:
    """Checked here step by step, independently of the search."""
    assert path.ndim == 2 and path.shape[1] == 2 and np.issubdtype(path.dtype, np.integer)
    assert tuple(path[0]) == start and tuple(path[-1]) == goal
    assert np.all(np.isfinite(costmap[path[:, 0], path[:, 1]])), "path crosses an obstacle"
    steps = np.diff(path, axis=0)
    assert np.all(np.abs(steps).max(axis=1) == 1), "path is not 8-connected"
    for (r, c), (dr, dc) in zip(path[:-1], steps, strict=True):
        if dr and dc:
            assert np.isfinite(costmap[r + dr, c]) and np.isfinite(costmap[r, c + dc]), \
                "diagonal step cuts a blocked corner"
    total = 0.0
    for a, b in itertools.pairwise(path):
        step = math.sqrt(2.0) if (a != b).all() else 1.0
        total += mpp * step * (float(costmap[tuple(a)]) + float(costmap[tuple(b)])) / 2.0
    assert total == pytest.approx(cost_m, rel=1e-9)


@settings(max_examples=120, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(rows=st.integers(1, 60), cols=st.integers(1, 60), obstacle_p=st.floats(0.0, 0.45),
       mpp=st.floats(0.05, 20.0), seed=st.integers(0, 2**32 - 1))
def test_astar_matches_dijkstra(rows: int, cols: int, obstacle_p: float, mpp: float,
                                seed: int) -> None:
    rng = np.random.default_rng(seed)
    cost = random_costmap(rng, rows, cols, obstacle_p)
    planner = AStarPlanner(cost, mpp)
    start = (int(rng.integers(rows)), int(rng.integers(cols)))
    ref = dijkstra(cost, mpp, start)
    # Several goals per planner, so the buffer reset between queries is exercised too.
    for _ in range(6):
        goal = (int(rng.integers(rows)), int(rng.integers(cols)))
        res = planner.plan(start, goal)
        if math.isinf(ref[goal]):
            assert res.path is None and math.isinf(res.cost_m)
        else:
            assert res.cost_m == pytest.approx(ref[goal], rel=1e-9, abs=1e-12)
            assert_valid_path(cost, mpp, res.path, start, goal, res.cost_m)
            assert path_cost(cost, mpp, res.path) == pytest.approx(res.cost_m, rel=1e-9)
            assert res.expanded >= 1


def test_move_mask_is_the_oracle_move_model() -> None:
    # Bit k of a cell is set exactly when the reference says the move by offset k is finite.
    rng = np.random.default_rng(3)
    cost = random_costmap(rng, 23, 31, 0.35)
    rows, cols = cost.shape
    mask = move_mask(pad_costmap(cost).ravel(), cols + 2).reshape(rows + 2, cols + 2)
    assert not mask[0].any() and not mask[-1].any() and not mask[:, 0].any()
    assert not mask[:, -1].any()
    for r in range(rows):
        for c in range(cols):
            for k in range(8):
                b = (r + int(DR[k]), c + int(DC[k]))
                inside = 0 <= b[0] < rows and 0 <= b[1] < cols
                allowed = inside and math.isfinite(move_cost(cost, 1.0, (r, c), b))
                assert bool(mask[r + 1, c + 1] >> k & 1) == allowed, (r, c, k)


def test_stops_when_goal_popped_not_generated() -> None:
    # The paper's Alg. 2 stops when the goal is first generated: the diagonal from (0, 1),
    # 3 + 3 sqrt 2 = 7.24 m. The optimum, 7.0 m, goes (0, 1) -> (0, 2) -> (1, 2).
    cost = np.array([[5.0, 1.0, 1.0], [5.0, 5.0, 5.0]], dtype=np.float32)
    res = astar(cost, 1.0, (0, 0), (1, 2))
    assert res.cost_m == pytest.approx(dijkstra(cost, 1.0, (0, 0))[1, 2], rel=1e-12)
    assert res.cost_m == pytest.approx(7.0, rel=1e-12)


def test_reused_buffers_give_fresh_results() -> None:
    rng = np.random.default_rng(7)
    cost = random_costmap(rng, 50, 70, 0.3)
    planner = AStarPlanner(cost, 0.5)
    cells = [(int(rng.integers(50)), int(rng.integers(70))) for _ in range(40)]
    for s, g in itertools.pairwise(cells):
        a = planner.plan(s, g)
        b = astar(cost, 0.5, s, g)  # fresh buffers
        assert a.cost_m == b.cost_m and a.expanded == b.expanded
        assert (a.path is None) == (b.path is None)
        if a.path is not None:
            assert np.array_equal(a.path, b.path)
    # After all those queries the buffers are back to their initial state.
    assert np.all(np.isinf(planner._g)) and np.all(planner._state == -1)


def test_start_equals_goal() -> None:
    res = astar(np.ones((5, 5), np.float32), 1.0, (2, 3), (2, 3))
    assert res.cost_m == 0.0 and res.path.tolist() == [[2, 3]] and res.expanded == 1


def test_open_grid_cost_is_octile_distance() -> None:
    res = astar(np.ones((40, 40), np.float32), 2.0, (0, 0), (30, 10))
    assert res.cost_m == pytest.approx(2.0 * (20 + 10 * math.sqrt(2.0)), rel=1e-12)


def test_no_corner_cutting_between_diagonal_obstacles() -> None:
    cost = np.ones((2, 2), np.float32)
    cost[0, 1] = cost[1, 0] = np.inf
    assert astar(cost, 1.0, (0, 0), (1, 1)).path is None
    assert math.isinf(move_cost(cost, 1.0, (0, 0), (1, 1)))


@pytest.mark.parametrize("start, goal", [
    ((0, 0), (4, 4)),  # goal on an obstacle
    ((4, 4), (0, 0)),  # start on an obstacle
    ((-1, 0), (0, 0)),  # start off the grid
    ((0, 0), (0, 5)),  # goal off the grid
])
def test_blocked_or_outside_endpoints_are_unreachable(start: tuple[int, int],
                                                      goal: tuple[int, int]) -> None:
    cost = np.ones((5, 5), np.float32)
    cost[4, 4] = np.inf
    res = astar(cost, 1.0, start, goal)
    assert res.path is None and math.isinf(res.cost_m) and res.expanded == 0
    assert not res.found


def test_walled_off_goal_is_unreachable_and_planner_still_works() -> None:
    cost = np.ones((20, 20), np.float32)
    cost[:, 10] = np.inf
    planner = AStarPlanner(cost, 1.0)
    res = planner.plan((5, 2), (5, 15))
    assert res.path is None and math.isinf(res.cost_m)
    assert res.expanded == 200  # the whole left half, then the open list ran dry
    assert planner.plan((5, 2), (5, 8)).cost_m == pytest.approx(6.0)


def test_planner_copies_costmap() -> None:
    cost = np.ones((10, 10), np.float32)
    planner = AStarPlanner(cost, 1.0)
    cost[:, 5] = np.inf
    assert planner.plan((0, 0), (0, 9)).cost_m == pytest.approx(9.0)


@pytest.mark.parametrize("cell", [(1.5, 2), (1,), "ab", (True, 1), np.eye(2, dtype=int)])
def test_non_integer_cell_is_input_error(cell: object) -> None:
    with pytest.raises(InputError,
                       match=r"start must be an integer \(row, col\) cell, got"):
        astar(np.ones((4, 4), np.float32), 1.0, cell, (0, 0))  # type: ignore[arg-type]


def test_bad_costmap_is_input_error() -> None:
    with pytest.raises(InputError, match=r"costmap values must be >= 1 cost per metre or"):
        AStarPlanner(np.zeros((4, 4), np.float32), 1.0)
