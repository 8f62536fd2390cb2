"""The report's dataclasses and their JSON: ``SimReport`` (``report.json``, schema-versioned),
the replans, first detections and contacts it lists, and the JSON cleaning (numpy to Python,
non-finite to null)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planner.core.atomic import atomic_write_json

REPORT_SCHEMA = "rover-mission/sim-report"
REPORT_SCHEMA_VERSION = 1
# Report positions and sizes to the centimetre.
DECIMALS = 2


@dataclass
class Replan:
    """One replan: when and where, why (the blocked cells on the route ahead and the detection
    points of that scan), remaining route length before/after, D* Lite expansions and cost."""

    t_s: float
    x_m: float
    y_m: float
    reason: str
    conflict_cells_rc: list[list[int]]
    conflict_xy_m: list[list[float]]
    detections_xy_m: list[list[float]]
    old_remaining_m: float
    new_remaining_m: float
    expanded: int
    cost_m: float
    start_rc: list[int]
    escaped: bool
    ok: bool


@dataclass
class RockEvent:
    """What the report says of a rock at an event: when (``t_s``), which (its index in the
    arena's rocks) and the rock's centre and size (truth, m). The fields come first, in this
    order, in each event below and in its JSON."""

    t_s: float
    rock: int
    x_m: float
    y_m: float
    diameter_m: float
    height_m: float


@dataclass
class Detection(RockEvent):
    """First sensor hit of one rock (truth attribution, for the report only: the perception
    sees only points). ``hidden``: not in the planner's map; ``placed``: a rock put on the
    route on purpose; ``on_route``: the planned route passes over it."""

    range_m: float
    rover_xy_m: list[float]
    hidden: bool
    placed: bool
    on_route: bool


@dataclass
class Collision(RockEvent):
    """A rover-rock contact. ``visibility``: what the cameras had of the rock before it
    (``RockLedger.visibility``): ``seen``, ``under_threshold``, ``occluded``, ``blind_zone``,
    ``outside_fov``."""

    hidden: bool
    detected_before: bool
    rover_xy_m: list[float]
    visibility: str = ""



def _clean(v: Any) -> Any:
    """JSON-safe: numpy scalars to Python, non-finite floats to None."""
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_clean(x) for x in v]
    if isinstance(v, np.ndarray):
        return _clean(v.tolist())
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


@dataclass
class SimReport:
    """The run's verdict and figures (``report.json``)."""

    verdict: str
    passed: bool
    reason: str
    odometer_m: float
    requirement_m: float
    planned_length_m: float
    final_dist_to_goal_m: float
    goal_tolerance_m: float
    replans: list[Replan]
    hidden: dict[str, Any]
    detections: list[Detection]
    collisions: list[Collision]
    max_tilt_deg: float
    sim_time_s: float
    wall_time_s: float
    real_time_factor: float
    physics_steps: int
    control_steps: int
    scans: int
    terrain_source: str
    arena: dict[str, Any]
    seed: int
    extra: dict[str, Any] = field(default_factory=dict)
    # Rocks touched by what the cameras had of them (RockLedger.visibility_section).
    contacts: dict[str, Any] = field(default_factory=dict)
    # The onboard navigation: back-off and re-scan recoveries (planner.onboard.recovery),
    # the local planner's motions by mode, vetoes, the local map, the tilt at the start.
    navigation: dict[str, Any] = field(default_factory=dict)
    # The tilt distribution against the rated slope and where the worst tilt was (tilt_section).
    tilt: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d = {"schema": REPORT_SCHEMA, "schema_version": REPORT_SCHEMA_VERSION, **d}
        d["replan_count"] = len(self.replans)
        d["collision_count"] = len(self.collisions)
        d["meets_requirement"] = self.odometer_m >= self.requirement_m
        return _clean(d)

    def summary(self) -> str:
        h = self.hidden
        return (f"verdict {self.verdict} ({'PASS' if self.passed else 'FAIL'}): {self.reason}; "
                f"odometer {self.odometer_m:.1f} m of {self.requirement_m:.0f} m required "
                f"(plan {self.planned_length_m:.1f} m); {len(self.replans)} replans; hidden "
                f"obstacles placed {h.get('placed', 0)}, met {h.get('met', 0)}, detected "
                f"{h.get('detected', 0)}, avoided {h.get('avoided', 0)}; collisions "
                f"{len(self.collisions)}; max tilt {self.max_tilt_deg:.1f} deg; sim "
                f"{self.sim_time_s:.0f} s in {self.wall_time_s:.1f} s wall "
                f"({self.real_time_factor:.0f}x real time)")

    def write(self, path: str | Path) -> Path:
        """Write ``report.json`` atomically."""
        return atomic_write_json(path, self.to_dict())
