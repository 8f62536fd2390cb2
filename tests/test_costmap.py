"""Cost layers compose into a float32 costmap; bad layers and costmaps are rejected."""

from __future__ import annotations

import numpy as np
import pytest

from planner.core.errors import InputError
from planner.costmap import (
    ArrayLayer,
    Layer,
    ObstacleLayer,
    check_costmap,
    compose,
    min_finite_cost,
)


def test_no_layers_is_base_cost() -> None:
    c = compose([], (3, 4))
    assert c.dtype == np.float32 and c.shape == (3, 4)
    assert np.all(c == 1.0)


def test_obstacle_layer_sets_inf_exactly_on_mask() -> None:
    rng = np.random.default_rng(0)
    mask = rng.random((20, 30)) < 0.3
    c = compose([ObstacleLayer(mask)], mask.shape)
    assert np.array_equal(np.isinf(c), mask)
    assert np.all(c[~mask] == 1.0)


def test_array_layers_add_weighted_and_order_does_not_matter() -> None:
    rng = np.random.default_rng(1)
    slope = rng.uniform(0, 30, (15, 10))
    sun = rng.uniform(0, 1, (15, 10))
    mask = rng.random((15, 10)) < 0.2
    layers = [ArrayLayer(slope, weight=0.1, name="slope"), ObstacleLayer(mask),
              ArrayLayer(sun, weight=2.0, name="sun")]
    a = compose(layers, (15, 10))
    b = compose(layers[::-1], (15, 10))
    np.testing.assert_allclose(a, b, rtol=1e-6)  # float32 rounding aside, order-free
    assert np.array_equal(np.isinf(a), np.isinf(b))
    expect = (1.0 + 0.1 * slope + 2.0 * sun).astype(np.float32)
    np.testing.assert_allclose(a[~mask], expect[~mask], rtol=1e-6)
    assert np.all(np.isinf(a[mask]))
    assert a.min() >= 1.0
    assert all(isinstance(layer, Layer) for layer in layers)


def test_zero_weight_layer_adds_nothing() -> None:
    c = compose([ArrayLayer(np.full((4, 4), 7.0), weight=0.0)], (4, 4))
    assert np.all(c == 1.0)


@pytest.mark.parametrize("values, weight", [
    (np.full((3, 3), -0.5), 1.0),
    (np.full((3, 3), np.nan), 1.0),
    (np.full((3, 3), np.inf), 1.0),
    (np.ones((3, 3)), -1.0),
    (np.ones(9), 1.0),
])
def test_array_layer_rejects_bad_input(values: np.ndarray, weight: float) -> None:
    with pytest.raises(InputError):
        ArrayLayer(values, weight=weight)


def test_layer_shape_mismatch_is_input_error() -> None:
    with pytest.raises(InputError, match="shape"):
        compose([ObstacleLayer(np.zeros((3, 3), bool))], (4, 4))
    with pytest.raises(InputError, match="shape"):
        compose([ArrayLayer(np.zeros((3, 3)))], (3, 4))


@pytest.mark.parametrize("bad", [
    np.array([[1.0, np.nan]]),
    np.array([[1.0, 0.5]]),
    np.array([[1.0, -np.inf]]),
    np.ones(5),
    np.ones((0, 3)),
])
def test_check_costmap_rejects(bad: np.ndarray) -> None:
    with pytest.raises(InputError):
        check_costmap(bad, 1.0)


@pytest.mark.parametrize("mpp", [0.0, -1.0, np.inf, np.nan])
def test_check_costmap_rejects_bad_scale(mpp: float) -> None:
    with pytest.raises(InputError, match=r"metres per pixel must be finite and > 0, got"):
        check_costmap(np.ones((2, 2)), mpp)


def test_check_costmap_returns_contiguous_float32() -> None:
    c = check_costmap(np.ones((4, 6))[:, ::2] * 2.0, 0.5)
    assert c.dtype == np.float32 and c.flags.c_contiguous and np.all(c == 2.0)


def test_min_finite_cost() -> None:
    assert min_finite_cost(np.array([[np.inf, 3.0], [2.5, np.inf]], np.float32)) == 2.5
    assert min_finite_cost(np.full((2, 2), np.inf, np.float32)) == 1.0
