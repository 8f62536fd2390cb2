"""The campaign grid: its axes, the task parameter dicts it expands to, their stable keys,
validation before any work starts, and the TOML spec file."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planner.config import OPTIMIZERS, config_from_dict, read_toml
from planner.core.errors import InputError
from planner.core.illumination import DEFAULT_SUN_AZIMUTH_DEG, DEFAULT_SUN_ELEVATION_DEG
from sim.studies.run_once import sim_config as _sim_config

# Grid axes (task parameters that vary); the summary breaks the pass rate down by each.
AXES = ("scene_seed", "sun_elevation_deg", "sun_azimuth_deg", "rock_k", "planner_seed",
        "optimizer", "hidden_rocks", "draw_seed")
KEY_HEX = 16  # 64 bits of SHA-256: collisions are negligible for any feasible campaign


@dataclass(frozen=True)
class CampaignGrid:
    """The campaign's parameter grid (the Cartesian product of the tuples) and the constants
    every task shares. ``mission``: planner config overrides (``planner.config`` keys, nested
    tables as dicts, no ``optimizer``: that is an axis); ``sim``: ``sim.episode.SimConfig``
    scalar overrides. Angles deg, lengths m."""

    scene_seeds: tuple[int, ...] = (0,)
    sun_elevations_deg: tuple[float, ...] = (DEFAULT_SUN_ELEVATION_DEG,)
    sun_azimuths_deg: tuple[float, ...] = (DEFAULT_SUN_AZIMUTH_DEG,)
    rock_k: tuple[float, ...] = (0.04,)
    planner_seeds: tuple[int, ...] = (0,)
    optimizers: tuple[str, ...] = ("field",)
    hidden_rocks: tuple[int, ...] = (3,)
    draw_seeds: tuple[int, ...] = (0,)
    extent_m: float = 2560.0
    mpp: float = 1.0
    mission: dict[str, Any] = field(default_factory=dict)
    sim: dict[str, Any] = field(default_factory=dict)

    @property
    def size(self) -> int:
        return math.prod(len(v) for v in (self.scene_seeds, self.sun_elevations_deg,
                                          self.sun_azimuths_deg, self.rock_k, self.planner_seeds,
                                          self.optimizers, self.hidden_rocks, self.draw_seeds))


def _canon(v: Any) -> Any:
    """Canonical JSON-able form: ints stay ints, other numbers become floats (so 20 and 20.0
    hash alike), tuples become lists, dict keys sorted by the encoder."""
    if isinstance(v, dict):
        return {str(k): _canon(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_canon(x) for x in v]
    if isinstance(v, bool | str) or v is None:
        return v
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, int):
        return v
    if isinstance(v, float):
        if not math.isfinite(v):
            raise InputError(f"campaign parameter {v!r}: expected a finite number")
        return float(v)
    raise InputError(f"campaign parameter {v!r}: unsupported type {type(v).__name__}")


def _float_params(p: dict[str, Any]) -> dict[str, Any]:
    for k in ("extent_m", "mpp", "rock_k", "sun_elevation_deg", "sun_azimuth_deg"):
        p[k] = float(p[k])
    return p


def _by_value(v: Any) -> Any:
    """Integral floats as ints, so a key depends on values, not on how they were typed."""
    if isinstance(v, dict):
        return {k: _by_value(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_by_value(x) for x in v]
    if isinstance(v, float) and v.is_integer():
        return int(v)
    return v


def canonical_params(params: dict[str, Any]) -> str:
    """The canonical JSON text of a task's parameters (what its key hashes): keys sorted,
    numbers by value (20 and 20.0 alike), no whitespace."""
    return json.dumps(_by_value(_canon(params)), sort_keys=True, separators=(",", ":"),
                      allow_nan=False)


def task_key(params: dict[str, Any]) -> str:
    """Stable key of a task: the first 16 hex digits of SHA-256 of its canonical parameters."""
    return hashlib.sha256(canonical_params(params).encode("utf-8")).hexdigest()[:KEY_HEX]


LAZY_DRAWS = 10_000  # more draws than this stay a range (never a list of 10^8 seeds)


def draw_seeds(n: int) -> tuple[int, ...] | range:
    """Draw seeds 0..n-1: a tuple, or for a huge ``n`` a ``range`` (lazy, same values)."""
    return range(n) if n > LAZY_DRAWS else tuple(range(n))


def _unique(values: Any) -> Any:
    """An axis without repeated values (by canonical value: 20 and 20.0 are one), order kept;
    a ``range`` is returned as it is (its values are distinct)."""
    if isinstance(values, range):
        return values
    seen: set[str] = set()
    out = []
    for v in values:
        c = json.dumps(_by_value(_canon(v)))
        if c not in seen:
            seen.add(c)
            out.append(v)
    return out


def iter_tasks(grid: CampaignGrid, validate: bool = True) -> Iterator[dict[str, Any]]:
    """The task parameter dicts of ``grid``, lazily, in a fixed order (draws innermost, so
    draws of one plan are neighbours: a worker's plan cache hits), without duplicates (each
    axis is deduplicated, so the product holds distinct tasks): memory does not grow with
    the grid. ``validate`` checks every scene, view, mission and sim setting first
    (``InputError`` on the first bad one), so a bad grid fails before any work starts."""
    if validate:
        validate_grid(grid)
    mission, sim = _canon(dict(grid.mission)), _canon(dict(grid.sim))
    axes = [_unique(a) for a in (grid.scene_seeds, grid.sun_elevations_deg,
                                 grid.sun_azimuths_deg, grid.rock_k, grid.planner_seeds,
                                 grid.optimizers, grid.hidden_rocks, grid.draw_seeds)]
    for seed, elev, az, k, pseed, opt, hidden, draw in itertools.product(*axes):
        p = _canon({"scene_seed": int(seed), "extent_m": grid.extent_m, "mpp": grid.mpp,
                    "rock_k": k, "sun_elevation_deg": elev, "sun_azimuth_deg": az,
                    "planner_seed": int(pseed), "optimizer": str(opt),
                    "hidden_rocks": int(hidden), "draw_seed": int(draw)})
        p["mission"], p["sim"] = json.loads(json.dumps(mission)), json.loads(json.dumps(sim))
        yield _float_params(p)


def expand_grid(grid: CampaignGrid, validate: bool = True) -> list[dict[str, Any]]:
    """``iter_tasks`` as a list (for grids that fit in memory)."""
    return list(iter_tasks(grid, validate))


def unique_size(grid: CampaignGrid) -> int:
    """The number of distinct tasks of ``grid`` (without expanding it)."""
    return math.prod(len(_unique(a)) for a in (
        grid.scene_seeds, grid.sun_elevations_deg, grid.sun_azimuths_deg, grid.rock_k,
        grid.planner_seeds, grid.optimizers, grid.hidden_rocks, grid.draw_seeds))


def validate_grid(grid: CampaignGrid) -> None:
    """Raise ``InputError`` naming the first bad setting of ``grid``."""
    from sim.scene import SceneParams
    from sim.scene.render import check_view_angles

    if grid.size == 0:
        raise InputError("campaign grid: every axis needs at least one value")
    for name, vals in (("scene seeds", grid.scene_seeds), ("planner seeds", grid.planner_seeds),
                       ("draw seeds", grid.draw_seeds), ("hidden rocks", grid.hidden_rocks)):
        if isinstance(vals, range):  # --draws N: 0..N-1, checked without iterating
            if vals.start < 0 or vals.step != 1:
                raise InputError(f"campaign {name}: expected integers >= 0, got {vals!r}")
            continue
        for v in vals:
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 0:
                raise InputError(f"campaign {name}: expected integers >= 0, got {v!r}")
    for name, vals in (("sun elevations", grid.sun_elevations_deg),
                       ("sun azimuths", grid.sun_azimuths_deg), ("rock k", grid.rock_k)):
        for v in vals:
            if isinstance(v, bool) or not isinstance(v, int | float | np.number) \
                    or not math.isfinite(v):
                raise InputError(f"campaign {name}: expected finite numbers, got {v!r}")
    for name, v in (("extent_m", grid.extent_m), ("mpp", grid.mpp)):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise InputError(f"campaign {name}: expected a finite number, got {v!r}")
    for name, v in (("[mission]", grid.mission), ("[sim]", grid.sim)):
        if not isinstance(v, dict):
            raise InputError(f"campaign {name}: expected a table, got {v!r}")
    for opt in grid.optimizers:
        if opt not in OPTIMIZERS:
            raise InputError(f"campaign optimizers: expected one of {', '.join(OPTIMIZERS)}, "
                             f"got {opt!r}")
    if "optimizer" in grid.mission:
        raise InputError("campaign [mission]: give the optimizer as the grid axis "
                         "'optimizers', not mission.optimizer")
    config_from_dict(dict(grid.mission))  # raises InputError naming the key
    sim_config(grid.sim)
    for k in grid.rock_k:
        _scene_params(0, grid.extent_m, grid.mpp, float(k)).validate()
    SceneParams(seed=0, extent_m=float(grid.extent_m), mpp=float(grid.mpp)).validate()
    for elev, az in itertools.product(grid.sun_elevations_deg, grid.sun_azimuths_deg):
        check_view_angles(float(elev), float(az), 0.0, 0.0)




def sim_config(overrides: dict[str, Any]) -> Any:
    """``sim.episode.SimConfig`` with scalar ``overrides`` (lists become tuples); ``InputError``
    on an unknown field, a nested one, or an out-of-range value."""
    return _sim_config(overrides, "campaign [sim]")


def _scene_params(seed: int, extent_m: float, mpp: float, rock_k: float) -> Any:
    from sim.scene import RockParams, SceneParams

    return SceneParams(seed=int(seed), extent_m=float(extent_m), mpp=float(mpp),
                       rocks=RockParams(k=float(rock_k)))


_GRID_KEYS = {"scene_seeds": int, "sun_elevations_deg": float, "sun_azimuths_deg": float,
              "rock_k": float, "planner_seeds": int, "optimizers": str, "hidden_rocks": int,
              "draw_seeds": int}
RUN_KEYS = ("timeout_s", "replay_sample", "workers", "scheduler", "flush_every", "engine",
            "retry", "tls_ca_file", "tls_cert", "tls_key")


def _cast(kind: type, x: Any) -> Any:
    """A spec value as ``kind``, strictly (no bool for a number, no 1.5 for an integer, no
    nan); ``ValueError`` otherwise."""
    if kind is str:
        if not isinstance(x, str):
            raise ValueError
        return x
    if isinstance(x, bool) or not isinstance(x, int | float):
        raise ValueError
    if kind is int:
        if not (isinstance(x, int) or float(x).is_integer()):
            raise ValueError
        return int(x)
    if not math.isfinite(x):
        raise ValueError
    return float(x)


def load_campaign_toml(path: str | Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """Read a campaign TOML file: returns (grid fields for ``CampaignGrid``, run settings).

    Tables: ``[grid]`` (the axes as lists; ``draws = N`` for draw seeds 0..N-1), ``[scene]``
    (``extent_m``, ``mpp``), ``[mission]`` (planner config keys), ``[sim]`` (SimConfig
    scalars), ``[run]`` (``RUN_KEYS``: engine settings, not part of the task keys)."""
    p = Path(path)
    doc = read_toml(p, "--spec", "a campaign TOML file")
    unknown = set(doc) - {"grid", "scene", "mission", "sim", "run"}
    if unknown:
        raise InputError(f"--spec {p}: unknown table(s) {sorted(unknown)}; expected grid, "
                         f"scene, mission, sim, run")
    for table in ("grid", "scene", "mission", "sim", "run"):
        if table in doc and not isinstance(doc[table], dict):
            raise InputError(f"--spec {p}: [{table}] must be a table, got {doc[table]!r}"[:200])
    grid: dict[str, Any] = {}
    g = dict(doc.get("grid", {}))
    if "draws" in g:
        if "draw_seeds" in g:
            raise InputError(f"--spec {p}: give [grid] draws or draw_seeds, not both")
        n = g.pop("draws")
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise InputError(f"--spec {p}: [grid] draws must be an integer >= 1, got {n!r}")
        grid["draw_seeds"] = draw_seeds(n)
    for k, v in g.items():
        if k not in _GRID_KEYS:
            raise InputError(f"--spec {p}: unknown [grid] key {k!r}; known: draws, "
                             f"{', '.join(_GRID_KEYS)}")
        vals = v if isinstance(v, list) else [v]
        try:
            grid[k] = tuple(_cast(_GRID_KEYS[k], x) for x in vals)
        except (TypeError, ValueError):
            raise InputError(f"--spec {p}: [grid] {k} must be a list of "
                             f"{_GRID_KEYS[k].__name__}, got {v!r}") from None
    for k, v in doc.get("scene", {}).items():
        if k not in ("extent_m", "mpp") or isinstance(v, bool) or not isinstance(v, int | float):
            raise InputError(f"--spec {p}: [scene] takes extent_m and mpp (numbers), got "
                             f"{k} = {v!r}")
        grid[k] = float(v)
    if "mission" in doc:
        grid["mission"] = dict(doc["mission"])
    if "sim" in doc:
        grid["sim"] = dict(doc["sim"])
    run = dict(doc.get("run", {}))
    bad = set(run) - set(RUN_KEYS)
    if bad:
        raise InputError(f"--spec {p}: unknown [run] key(s) {sorted(bad)}; known: "
                         f"{', '.join(RUN_KEYS)}")
    return grid, run

