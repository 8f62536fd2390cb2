"""What every optimiser returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from planner.optimize.problem import Evaluation


@dataclass
class OptimizerResult:
    name: str
    best: Evaluation | None
    evaluations: int  # distinct pairs planned
    trace: list[dict[str, Any]] = field(default_factory=list)
    # The full per-iteration paths of SA (kept in memory for replay; not all go to JSON).
    trace_paths: list[Any] = field(default_factory=list)
