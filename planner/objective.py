"""Objectives over the length ``L`` (metres) the rover will drive, along the waypoint polyline.

``deviation`` is the paper's: minimise |L - R|. It is happy with a plan short of the
requirement (the paper's own final path was 541.8 m against 550 m). ``at-least`` is what the
mission means: L >= R with the least excess; a short plan always loses to any long-enough one.

A goal must also be worth driving to: ``min_view`` is the least fraction of the pit a vantage
must see (``planner.vantage``). The solution space holds only goals that meet it, so the
energy stays a function of the length; ``meets_requirement`` checks both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# Added to the shortfall of a too-short plan: larger than any excess a plan in the band can have.
SHORT_PENALTY_M = 1.0e4


@dataclass(frozen=True)
class Objective:
    name: str
    requirement_m: float
    margin_m: float = 0.0
    min_view: float = 0.0

    @property
    def target_m(self) -> float:
        return self.requirement_m + (self.margin_m if self.name == "at-least" else 0.0)

    def energy(self, length_m: float) -> float:
        """Energy in metres (lower is better); ``inf`` for an unreachable goal."""
        if not math.isfinite(length_m):
            return math.inf
        if self.name == "deviation":
            return abs(length_m - self.requirement_m)
        excess = length_m - self.target_m
        return excess if excess >= 0 else SHORT_PENALTY_M - excess

    def meets_requirement(self, length_m: float, view: float | None = None) -> bool:
        """The traverse is long enough and (when ``view`` is given) the goal sees enough."""
        ok = math.isfinite(length_m) and length_m >= self.requirement_m
        return ok and (view is None or not math.isfinite(view) or view >= self.min_view)


def make_objective(name: str, requirement_m: float, margin_m: float = 0.0,
                   min_view: float = 0.0) -> Objective:
    if name not in ("deviation", "at-least"):
        raise ValueError(f"unknown objective {name!r}")
    return Objective(name, requirement_m, margin_m, min_view)
