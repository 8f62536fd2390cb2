"""Costmaps as a sum of separate cost layers (Nav2 style).

A costmap is a float32 array ``(rows, cols)`` of cost per metre of travel: 1.0 on free ground,
more where a layer adds cost (slope, sun, ...), ``inf`` where impassable; the pixel scale
``mpp`` travels beside it. The searches charge a move between neighbours ``a`` and ``b``
``mpp * step * (c[a] + c[b]) / 2`` (see ``planner.search._kernels``).

Each layer is one concept: ``ObstacleLayer`` turns a mask (an occupancy grid or a C-space) into
``inf``; ``ArrayLayer`` adds a non-negative cost per metre from an array, scaled by a weight;
``LimitLayer`` is a terrain quantity with a hard limit, a cost that grows toward it and ``inf``
beyond (``slope_layer``: slope over the rover's footprint against its planning limit;
``step_layer``: the step against the clearance).
Layers add into a float64 accumulator that is rounded to float32 once at the end; additions
commute and ``inf + x = inf``, so the order of the layers does not matter (up to rounding).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from planner.core.errors import InputError

BASE_COST = 1.0


@runtime_checkable
class Layer(Protocol):
    """Anything that can add itself into a costmap accumulator in place."""

    name: str

    def apply(self, cost: np.ndarray) -> None:
        """Add this layer's cost per metre into ``cost`` (float64, modified in place)."""
        ...


def _check_shape(name: str, array: np.ndarray, shape: tuple[int, int]) -> None:
    if array.shape != tuple(shape):
        raise InputError(f"cost layer {name!r} has shape {array.shape}, expected {tuple(shape)}")


@dataclass(frozen=True)
class ObstacleLayer:
    """Cells where ``mask`` is True become impassable (cost ``inf``)."""

    mask: np.ndarray
    name: str = "obstacles"

    def __post_init__(self) -> None:
        m = np.asarray(self.mask)
        if m.ndim != 2:
            raise InputError(f"cost layer {self.name!r} mask must be 2-D, got shape {m.shape}")
        object.__setattr__(self, "mask", m.astype(bool, copy=False))

    def apply(self, cost: np.ndarray) -> None:
        _check_shape(self.name, self.mask, cost.shape)
        cost[self.mask] = np.inf


@dataclass(frozen=True)
class ArrayLayer:
    """Adds ``weight * values`` cost per metre (``values`` finite and >= 0, ``weight`` >= 0).

    For instance slope in degrees with ``weight`` 0.1 makes a 10 deg cell cost 2 per metre.
    Impassable ground belongs in an ``ObstacleLayer``, not here.
    """

    values: np.ndarray
    weight: float = 1.0
    name: str = "array"

    def __post_init__(self) -> None:
        v = np.asarray(self.values, dtype=np.float64)
        if v.ndim != 2:
            raise InputError(f"cost layer {self.name!r} must be 2-D, got shape {v.shape}")
        if not np.isfinite(self.weight) or self.weight < 0:
            raise InputError(f"cost layer {self.name!r} weight must be finite and >= 0, "
                             f"got {self.weight}")
        if not np.isfinite(v).all() or (v.size and float(v.min()) < 0.0):
            raise InputError(f"cost layer {self.name!r} values must be finite and >= 0 "
                             "(mark impassable cells with an ObstacleLayer)")
        object.__setattr__(self, "values", v)

    def apply(self, cost: np.ndarray) -> None:
        _check_shape(self.name, self.values, cost.shape)
        if self.weight != 0.0:
            cost += self.weight * self.values


@dataclass(frozen=True)
class LimitLayer:
    """A terrain quantity ``values`` (>= 0) with a hard limit: cells above ``limit`` are
    impassable; below it a cell costs ``weight * (soft / limit) ** exponent`` more per metre,
    at most ``weight`` (so at the limit ``weight`` more; flat ground nothing). ``soft`` is the
    quantity the cost grows with: ``values`` itself by default, or, say, its maximum over a
    corridor, so that routes also keep a distance from steep ground (as Nav2's inflation
    layer keeps one from obstacles)."""

    values: np.ndarray
    limit: float
    weight: float = 1.0
    exponent: float = 2.0
    name: str = "limit"
    soft: np.ndarray | None = None

    def __post_init__(self) -> None:
        v = np.asarray(self.values, dtype=np.float32)
        if v.ndim != 2 or not np.isfinite(v).all() or (v.size and float(v.min()) < 0.0):
            raise InputError(f"cost layer {self.name!r} values must be a finite 2-D grid >= 0")
        if self.soft is not None:
            sv = np.asarray(self.soft, dtype=np.float32)
            if sv.shape != v.shape or not np.isfinite(sv).all() or float(sv.min()) < 0.0:
                raise InputError(f"cost layer {self.name!r} soft values must be finite, >= 0, "
                                 f"of the values' shape")
            object.__setattr__(self, "soft", sv)
        for key in ("limit", "weight", "exponent"):
            x = getattr(self, key)
            if not np.isfinite(x) or x < 0 or (key == "limit" and x == 0):
                raise InputError(f"cost layer {self.name!r} {key} must be finite and "
                                 f"{'> 0' if key == 'limit' else '>= 0'}, got {x}")
        object.__setattr__(self, "values", v)

    def apply(self, cost: np.ndarray) -> None:
        _check_shape(self.name, self.values, cost.shape)
        v = self.values
        soft = v if self.soft is None else self.soft
        if self.weight != 0.0:
            cost += self.weight * np.minimum(soft / np.float32(self.limit), 1.0) ** self.exponent
        cost[v > self.limit] = np.inf


def slope_layer(slope_deg: np.ndarray, limit_deg: float, weight: float,
                corridor_slope_deg: np.ndarray | None = None) -> LimitLayer:
    """Slope over the rover's footprint: impassable above ``limit_deg``, costing up to
    ``weight`` more per metre as the slope (or ``corridor_slope_deg``, the steepest slope
    near the cell) approaches it (quadratically: gentle ground is nearly free, ground near the
    limit is avoided unless the detour is long)."""
    return LimitLayer(slope_deg, limit_deg, weight, 2.0, "slope", corridor_slope_deg)


def step_layer(step_m: np.ndarray, max_step_m: float, weight: float) -> LimitLayer:
    """Step over the rover's footprint: impassable above the clearance, linear cost below."""
    return LimitLayer(step_m, max_step_m, weight, 1.0, "step")


def compose(layers: Iterable[Layer], shape: tuple[int, int]) -> np.ndarray:
    """Costmap of ``shape`` (float32, cost per metre): ``BASE_COST`` plus every layer."""
    if len(shape) != 2 or min(shape) < 1:
        raise InputError(f"costmap shape must be (rows, cols) >= 1, got {shape}")
    cost = np.full(tuple(int(s) for s in shape), BASE_COST, dtype=np.float64)
    for layer in layers:
        layer.apply(cost)
    return cost.astype(np.float32)


def check_costmap(costmap: np.ndarray, mpp: float) -> np.ndarray:
    """Validate a costmap for the searches and return it as C-contiguous float32.

    Raises ``InputError`` unless it is 2-D, every cost is >= 1 or ``inf`` (no NaN), and
    ``mpp`` is finite and > 0.
    """
    if not (np.isfinite(mpp) and mpp > 0):
        raise InputError(f"metres per pixel must be finite and > 0, got {mpp}")
    c = np.ascontiguousarray(costmap, dtype=np.float32)
    if c.ndim != 2 or min(c.shape) < 1:
        raise InputError(f"costmap must be a non-empty 2-D array, got shape {c.shape}")
    # NaN fails "c >= 1", so one comparison catches NaN, -inf and costs below 1.
    if not (c >= BASE_COST).all():
        raise InputError("costmap values must be >= 1 cost per metre or inf (impassable)")
    return c


def min_finite_cost(costmap: np.ndarray) -> float:
    """Least finite cost per metre in ``costmap`` (``BASE_COST`` if none is finite): the
    scale of the octile heuristic."""
    least = float(np.min(costmap, where=np.isfinite(costmap), initial=np.inf))
    return least if np.isfinite(least) else BASE_COST
