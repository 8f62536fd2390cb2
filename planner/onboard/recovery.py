"""Recovery: what the rover does before it calls itself stuck (as flight rovers do when their
navigator finds no way on: stop, back off along the way it came, image again, plan again).

A recovery is started by the caller when progress has stalled, when the local planner finds
no clear motion at all, or when the global replanner finds no route. It then runs over
control steps:

1. ``backoff``: straight back at ``speed_m_s`` for up to ``backoff_m``, as far as the
   footprint stays clear behind (the caller checks it on the local map each step), for at
   most ``max_s``;
2. ``rescan``: stop; the caller scans with every camera, lifts the local planner's vetoes
   (the place is seen afresh) and replans.

At most ``max_attempts`` recoveries in a run; after that a stall is a verdict.
"""

from __future__ import annotations

from dataclasses import dataclass

from planner.core.errors import InputError


@dataclass(frozen=True)
class RecoveryConfig:
    """Attempts per run, back-off distance (m), speed (m/s) and time limit (s)."""

    max_attempts: int = 4
    backoff_m: float = 0.8
    speed_m_s: float = 0.15
    max_s: float = 12.0

    def __post_init__(self) -> None:
        if not (self.max_attempts >= 0 and self.backoff_m > 0 and self.speed_m_s > 0
                and self.max_s > 0):
            raise InputError(f"recovery: expected max_attempts >= 0 and positive distances, "
                             f"speed and time, got {self}")


@dataclass
class RecoveryRecord:
    """One recovery: when, where and why it started, how far it backed off (m)."""

    t_s: float
    x_m: float
    y_m: float
    reason: str
    backed_m: float = 0.0
    done: bool = False


class Recovery:
    """The back-off and re-scan state machine (see the module doc)."""

    def __init__(self, config: RecoveryConfig | None = None) -> None:
        self.config = config or RecoveryConfig()
        self.records: list[RecoveryRecord] = []
        self.phase = ""  # "" (not recovering), "backoff" or "rescan"
        self._start = (0.0, 0.0, 0.0)

    @property
    def active(self) -> bool:
        return bool(self.phase)

    @property
    def attempts_left(self) -> int:
        return self.config.max_attempts - len(self.records)

    def start(self, t_s: float, x_m: float, y_m: float, reason: str) -> bool:
        """Begin a recovery; False (and nothing starts) when none is left."""
        if self.active:
            return True
        if self.attempts_left <= 0:
            return False
        self.records.append(RecoveryRecord(t_s, x_m, y_m, reason))
        self.phase = "backoff"
        self._start = (t_s, x_m, y_m)
        return True

    def step(self, t_s: float, x_m: float, y_m: float, clear_behind_m: float) -> float:
        """The forward speed to drive now (m/s; negative: backwards) while backing off, given
        how far behind the footprint is clear; moves to ``rescan`` when the back-off is
        done."""
        if self.phase != "backoff":
            return 0.0
        t0, x0, y0 = self._start
        backed = ((x_m - x0) ** 2 + (y_m - y0) ** 2) ** 0.5
        self.records[-1].backed_m = backed
        cfg = self.config
        if backed >= cfg.backoff_m or clear_behind_m < 0.1 or t_s - t0 > cfg.max_s:
            self.phase = "rescan"
            return 0.0
        return -cfg.speed_m_s

    def finish(self) -> None:
        """The re-scan and replan are done: back to driving."""
        if self.records:
            self.records[-1].done = True
        self.phase = ""

    def summary(self) -> dict[str, object]:
        """For the report: attempts, their reasons and back-off distances."""
        return {"attempts": len(self.records), "max_attempts": self.config.max_attempts,
                "reasons": [r.reason for r in self.records],
                "backed_m": [round(r.backed_m, 2) for r in self.records],
                "at_xy_m": [[round(r.x_m, 2), round(r.y_m, 2)] for r in self.records],
                "t_s": [round(r.t_s, 2) for r in self.records]}
