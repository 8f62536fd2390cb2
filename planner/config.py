"""Mission configuration: requirement, band, footprints, objective, optimiser, SA schedule,
hazard detection settings, the image's illumination, the pit's size bounds and whether to plan
on an image too coarse for the hazards.

Defaults are the paper's values. A TOML file overrides any of them::

    requirement_m = 550.0
    optimizer = "field"          # field | sa | exhaustive (planner.optimize.registry)
    objective = "at-least"       # at-least | deviation
    [band]
    inner_m = 250.0
    outer_m = 750.0
    candidates = 10000
    [lander]
    diameter_m = 50.0
    [rover]
    width_m = 1.0
    max_slope_deg = 20.0         # rated slope
    [terrain]                    # slope and step layers from the DTM (or photoclinometry)
    source = "auto"              # auto | none
    [goal]
    mode = "vantage"             # vantage | nearest-rim (the paper's)
    min_view = 0.25
    [sa]
    iterations = 100
    allow_unresolved = false     # plan on an image too coarse for min_diameter_m hazards
    [hazards]                    # planner.orbital.hazards.HazardParams, but the sun
    min_diameter_m = 2.0
    [pit]                        # planner.orbital.pit_params.PitParams: the target's size
    min_diameter_m = 30.0
    min_diameter_px = 20.0
    [illumination]               # the image's sun (its label); omitted = unknown
    sun_elevation_deg = 30.0
    sun_azimuth_deg = 125.0

Every number is checked finite and in range; a bad key or value is an ``InputError`` naming it.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from planner.core.errors import InputError
from planner.core.illumination import Illumination
from planner.optimize.registry import optimizer_names
from planner.orbital.hazards.params import HazardParams
from planner.orbital.pit_params import PitParams

# The registered optimisers when this module was imported (command-line choices); validation
# asks the registry itself.
OPTIMIZERS = optimizer_names()
OBJECTIVES = ("at-least", "deviation")
TERRAIN_SOURCES = ("auto", "none")
GOAL_MODES = ("vantage", "nearest-rim")


@dataclass(frozen=True)
class BandConfig:
    """Landing-zone candidate band around the pit centre (the paper: 250-750 m, 10,000)."""

    inner_m: float = 250.0
    outer_m: float = 750.0
    candidates: int = 10_000


@dataclass(frozen=True)
class LanderConfig:
    """The LZ circle (``diameter_m``, the paper's: clear of hazards) and the lander's slope
    limit: the plane over ``footprint_m`` at the LZ centre tilts at most ``max_slope_deg``
    (the Apollo LM's legs spanned 9.4 m and it was designed for 12 deg; a smaller lander with
    a narrower stance takes less)."""

    diameter_m: float = 50.0
    max_slope_deg: float = 10.0
    footprint_m: float = 10.0


@dataclass(frozen=True)
class RoverConfig:
    """Rover footprint for its configuration space. ``margin_m`` pads it for orbital-map error;
    ``goal_standoff_m`` keeps the goal that far back from the detected pit edge (walls are
    near-vertical and the detected outline is only as good as the shadows)."""

    width_m: float = 1.0
    margin_m: float = 0.5
    footprint: str = "square"
    goal_standoff_m: float = 3.0
    # Rated slope: the steepest ground the rover may drive (a hard limit for the plan and the
    # verdict's unsafe_tilt). 20 deg is the figure quoted for Chang'e 3's Yutu (140 kg).
    max_slope_deg: float = 20.0
    # Largest step (bump or hole against the plane of the footprint) it may straddle: its
    # ground clearance (models/rover.xml).
    max_step_m: float = 0.18


@dataclass(frozen=True)
class TerrainConfig:
    """Terrain layers of the costmap (``planner.terrain``). ``source``: ``"auto"`` plans on the
    DTM given, else on photoclinometry from the image when its sun is known; ``"none"`` plans
    on the hazard map alone (the paper). Slopes are over ``rover_baseline_m``. The plan keeps
    ``slope_margin_deg`` under the rated slope on the DTM: an orbital DTM smooths crater walls
    narrower than its resolution (``bench/bench_terrain.py`` measures by how much). Cost per
    metre grows as ``slope_cost * (slope / limit)^2`` up to the limit, the slope being the
    steepest within ``corridor_m`` (a route keeps its distance from steep ground: the rover
    strays a few metres off it when it replans round rocks), and ``step_cost * step /
    max_step``; ground steeper than ``wall_slope_deg`` is a hazard (a wall) for the lander and
    the rover alike, even where the image detector missed it. ``refine_m``: with the sun
    known, a DTM is refined by photoclinometry below this scale (``planner.terrain.
    refine_with_shading``; 0: use the DTM as it is)."""

    source: str = "auto"
    refine_m: float = 4.0
    rover_baseline_m: float = 3.0
    slope_margin_deg: float = 6.0
    slope_cost: float = 3.0
    corridor_m: float = 4.0
    step_cost: float = 1.0
    wall_slope_deg: float = 25.0


@dataclass(frozen=True)
class GoalConfig:
    """The goal. ``"vantage"``: a place on the rim where the rover can stand (free, within its
    slope limit, ``rover.goal_standoff_m`` to ``+ search_m`` back from the pit's edge) and
    from whose camera, ``mast_height_m`` above the ground, at least ``min_view`` of the pit's
    floor and walls (by surface area, on the DTM) is in sight; candidates every ``spacing_m``.
    ``"nearest-rim"``: the paper's goal, the ring of rim cells at the stand-off, each start
    paired with the nearest (Table I)."""

    mode: str = "vantage"
    search_m: float = 15.0
    spacing_m: float = 3.0
    mast_height_m: float = 1.0
    min_view: float = 0.25


@dataclass(frozen=True)
class SAConfig:
    """Simulated annealing schedule: ``T_i = cooling * T_(i-1)``, energies in metres.

    ``step_m`` is the standard deviation of the successor's displacement at ``T0``; it shrinks
    in proportion to ``T`` (never below ``min_step_m``), so the search is global early and local
    late, as the paper describes.
    """

    iterations: int = 100
    t0_m: float = 40.0
    cooling: float = 0.95
    step_m: float = 200.0
    min_step_m: float = 3.0


@dataclass(frozen=True)
class MissionConfig:
    requirement_m: float = 550.0  # the ConOps traverse (GLXP asked 500 m)
    objective: str = "at-least"
    optimizer: str = "field"
    # at-least plans for requirement + margin, so that the drive still meets the requirement
    # when it strays from the plan: the follower cuts corners, and a replan round a rock or
    # off a slope takes another way of nearly the same cost (on terrain costs, 5-10 % shorter
    # or longer; the default run drove 548 m of a 555 m plan). 0 gives the bare requirement.
    length_margin_m: float = 25.0
    band: BandConfig = field(default_factory=BandConfig)
    lander: LanderConfig = field(default_factory=LanderConfig)
    rover: RoverConfig = field(default_factory=RoverConfig)
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    goal: GoalConfig = field(default_factory=GoalConfig)
    sa: SAConfig = field(default_factory=SAConfig)
    # Detection settings; the sun is not among them (it is the image's, in `illumination`).
    hazards: HazardParams = field(default_factory=HazardParams)
    illumination: Illumination = field(default_factory=Illumination)
    pit: PitParams = field(default_factory=PitParams)
    # An image whose pixels cannot show hazards of hazards.min_diameter_m (planner.orbital.
    # hazards.resolution) is refused unless this is set; the plan then records it.
    allow_unresolved: bool = False

    def __post_init__(self) -> None:
        validate(self)

    def replace(self, **changes: Any) -> MissionConfig:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def validate(cfg: MissionConfig) -> None:
    def need(ok: bool, what: str) -> None:
        if not ok:
            raise InputError(f"mission config: {what}")

    for where, section in (("", cfg), *((f"{k}.", getattr(cfg, k)) for k in _SECTIONS)):
        for f in dataclasses.fields(section):
            v = getattr(section, f.name)
            if isinstance(v, float):
                need(math.isfinite(v), f"{where}{f.name} must be finite, got {v}")
    names = optimizer_names()
    need(cfg.optimizer in names, f"optimizer must be one of {', '.join(names)}, "
         f"got {cfg.optimizer!r}")
    need(cfg.objective in OBJECTIVES, f"objective must be one of {', '.join(OBJECTIVES)}, "
         f"got {cfg.objective!r}")
    need(cfg.requirement_m > 0, f"requirement_m must be > 0, got {cfg.requirement_m}")
    need(cfg.length_margin_m >= 0, f"length_margin_m must be >= 0, got {cfg.length_margin_m}")
    need(0 <= cfg.band.inner_m < cfg.band.outer_m,
         f"band needs 0 <= inner_m < outer_m, got {cfg.band.inner_m}, {cfg.band.outer_m}")
    need(1 <= cfg.band.candidates <= 1_000_000,
         f"band.candidates must be 1..1000000, got {cfg.band.candidates}")
    need(cfg.lander.diameter_m > 0, f"lander.diameter_m must be > 0, got {cfg.lander.diameter_m}")
    need(cfg.rover.width_m > 0, f"rover.width_m must be > 0, got {cfg.rover.width_m}")
    need(cfg.rover.margin_m >= 0, f"rover.margin_m must be >= 0, got {cfg.rover.margin_m}")
    need(cfg.rover.goal_standoff_m >= 0,
         f"rover.goal_standoff_m must be >= 0, got {cfg.rover.goal_standoff_m}")
    need(cfg.rover.footprint in ("square", "disc"),
         f"rover.footprint must be 'square' or 'disc', got {cfg.rover.footprint!r}")
    r, t, g, ld = cfg.rover, cfg.terrain, cfg.goal, cfg.lander
    need(0 < r.max_slope_deg < 60, f"rover.max_slope_deg must be in (0, 60), got "
         f"{r.max_slope_deg}")
    need(r.max_step_m > 0, f"rover.max_step_m must be > 0, got {r.max_step_m}")
    need(0 < ld.max_slope_deg < 60 and ld.footprint_m > 0,
         f"lander.max_slope_deg must be in (0, 60) and lander.footprint_m > 0, got "
         f"{ld.max_slope_deg}, {ld.footprint_m}")
    need(t.source in TERRAIN_SOURCES, f"terrain.source must be one of "
         f"{', '.join(TERRAIN_SOURCES)}, got {t.source!r}")
    need(t.rover_baseline_m > 0, f"terrain.rover_baseline_m must be > 0, got "
         f"{t.rover_baseline_m}")
    need(t.refine_m >= 0, f"terrain.refine_m must be >= 0 (0: no refinement), got "
         f"{t.refine_m}")
    need(0 <= t.slope_margin_deg < r.max_slope_deg,
         f"terrain.slope_margin_deg must be in [0, rover.max_slope_deg), got "
         f"{t.slope_margin_deg}")
    need(t.corridor_m >= 0, f"terrain.corridor_m must be >= 0, got {t.corridor_m}")
    need(t.slope_cost >= 0 and t.step_cost >= 0,
         f"terrain.slope_cost and step_cost must be >= 0, got {t.slope_cost}, {t.step_cost}")
    need(r.max_slope_deg <= t.wall_slope_deg < 90,
         f"terrain.wall_slope_deg must be in [rover.max_slope_deg, 90), got "
         f"{t.wall_slope_deg}")
    need(g.mode in GOAL_MODES, f"goal.mode must be one of {', '.join(GOAL_MODES)}, got "
         f"{g.mode!r}")
    need(g.search_m >= 0 and g.spacing_m > 0 and g.mast_height_m > 0,
         f"goal.search_m must be >= 0, goal.spacing_m and mast_height_m > 0, got "
         f"{g.search_m}, {g.spacing_m}, {g.mast_height_m}")
    need(0 <= g.min_view <= 1, f"goal.min_view must be in [0, 1], got {g.min_view}")
    need(1 <= cfg.sa.iterations <= 100_000, f"sa.iterations must be 1..100000, "
         f"got {cfg.sa.iterations}")
    need(cfg.sa.t0_m > 0, f"sa.t0_m must be > 0, got {cfg.sa.t0_m}")
    need(0 < cfg.sa.cooling < 1, f"sa.cooling must be in (0, 1), got {cfg.sa.cooling}")
    need(cfg.sa.step_m > 0 and cfg.sa.min_step_m > 0,
         f"sa.step_m and sa.min_step_m must be > 0, got {cfg.sa.step_m}, {cfg.sa.min_step_m}")
    need(isinstance(cfg.hazards, HazardParams), "[hazards] must be detection settings")
    need(isinstance(cfg.illumination, Illumination), "[illumination] must be the image's sun")
    for key in ("sun_elevation_deg", "sun_azimuth_deg"):
        need(getattr(cfg.hazards, key) is None,
             f"hazards.{key} is the image's illumination: give it in [illumination]")
    need(isinstance(cfg.pit, PitParams), "[pit] must be pit search settings")
    need(isinstance(cfg.allow_unresolved, bool),
         f"allow_unresolved must be true or false, got {cfg.allow_unresolved!r}")
    for section, prefix, check in (("hazards", "hazard params: ", cfg.hazards.validate),
                                   ("pit", "pit params: ", cfg.pit.validate)):
        try:
            check()
        except InputError as exc:
            raise InputError(f"mission config: [{section}] {str(exc).removeprefix(prefix)}"
                             ) from None


_SECTIONS = {"band": BandConfig, "lander": LanderConfig, "rover": RoverConfig,
             "terrain": TerrainConfig, "goal": GoalConfig, "sa": SAConfig,
             "hazards": HazardParams, "illumination": Illumination, "pit": PitParams}


def _coerce(value: Any, hint: Any, key: str) -> Any:
    """``value`` as the field type ``hint`` (int -> float, list -> tuple, None for optional
    fields), or an ``InputError`` naming ``key``."""
    args = typing.get_args(hint)
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        if value is None and type(None) in args:
            return None
        (hint,) = [a for a in args if a is not type(None)]
        args = typing.get_args(hint)
    if typing.get_origin(hint) is tuple:
        if not isinstance(value, list | tuple) or len(value) != len(args):
            raise InputError(f"mission config: {key} must be a list of {len(args)} numbers, "
                             f"got {value!r}")
        return tuple(_coerce(v, a, key) for v, a in zip(value, args, strict=True))
    if hint is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, hint) or isinstance(value, bool) != (hint is bool):
        raise InputError(f"mission config: {key} must be {hint.__name__}, got {value!r}")
    return value


def _build(cls: type, data: dict[str, Any], where: str) -> Any:
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if key not in fields:
            raise InputError(f"mission config: unknown key {where}{key!r}; known: "
                             f"{', '.join(sorted(fields))}")
        if key in _SECTIONS and cls is MissionConfig:
            if not isinstance(value, dict):
                raise InputError(f"mission config: [{key}] must be a table")
            kwargs[key] = _build(_SECTIONS[key], value, f"{key}.")
            continue
        kwargs[key] = _coerce(value, hints[key], f"{where}{key}")
    try:
        return cls(**kwargs)
    except InputError as exc:
        if where != "illumination.":
            raise
        # Illumination checks itself on construction: say where in the config it was.
        raise InputError(f"mission config: [illumination] "
                         f"{str(exc).removeprefix('illumination: ')}") from None


def config_from_dict(data: dict[str, Any]) -> MissionConfig:
    return _build(MissionConfig, data, "")


def load_config(path: str | Path | None) -> MissionConfig:
    """Read a mission config TOML file; ``None`` gives the defaults."""
    if path is None:
        return MissionConfig()
    return config_from_dict(read_toml(path, "--config", "a TOML mission config"))


def read_toml(path: str | Path, option: str, expected: str) -> dict[str, Any]:
    """Parse a TOML file named by a command-line ``option``; one-line errors name both."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{option} {p}: no such file; expected {expected}")
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{option} {p}: not valid TOML ({str(exc).splitlines()[0]})") from None
