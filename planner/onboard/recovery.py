"""Recovery: what the rover does before it calls itself stuck (as flight rovers do when their
navigator finds no way on: stop, back off the way it came, image again, plan again).

A recovery is started by the caller when progress has stalled, when the local planner finds
no clear motion at all, or when the global replanner finds no route. It then runs over
control steps:

1. ``backoff``: backwards along its own track (``start`` takes the recent track), at
   ``speed_m_s``, for up to ``backoff_m``: the way it came is ground it stood on, the one way
   out of a pocket it drove into. Steered by pure pursuit on the reversed track (the rear is
   the nose); the caller checks the footprint behind on the local map each step and the
   back-off ends where it is not clear, or after ``max_s``;
2. ``rescan``: stop; the caller scans with every camera and replans.

At most ``max_attempts`` recoveries in a run; after that a stall is a verdict.
Units: m, s, rad; site frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.core.errors import InputError

LOOKAHEAD_M = 0.5  # pure pursuit on the reversed track
SAMPLE_M = 0.05  # track points closer than this to the last kept one are skipped


@dataclass(frozen=True)
class RecoveryConfig:
    """Attempts per run, back-off distance (m), speed (m/s), time limit (s) and the most
    yaw rate it steers with (rad/s)."""

    max_attempts: int = 4
    backoff_m: float = 1.0
    speed_m_s: float = 0.15
    max_s: float = 15.0
    omega_max_rad_s: float = 0.4
    # How far (m) the rover must be from where it last lifted its vetoes before it may lift
    # them again (``may_lift_vetoes``).
    relift_m: float = 5.0

    def __post_init__(self) -> None:
        if not (self.max_attempts >= 0 and self.backoff_m > 0 and self.speed_m_s > 0
                and self.max_s > 0 and self.omega_max_rad_s > 0 and self.relift_m >= 0):
            raise InputError(f"recovery: expected max_attempts >= 0 and positive distances, "
                             f"speed, time and yaw rate, got {self}")


def may_lift_vetoes(last_lift_xy_m: tuple[float, float] | None, xy_m: tuple[float, float],
                    relift_m: float) -> bool:
    """Whether the rover, with no route left, may lift its footprint vetoes at ``xy_m``: the
    first time, and again only ``relift_m`` away from where it last did. Lifted twice at one
    place, the vetoes let the replan take the ways they shut, the footprint check shuts them
    again, and the rover shuttles between them until its time runs out (a held-out run, seed
    61, sun 15 deg, k 0.08, did so for 1,900 s within 3 m); refused, the back-off recovery
    (vetoes kept) and then ``stuck`` follow."""
    return last_lift_xy_m is None or math.dist(last_lift_xy_m, xy_m) >= relift_m


@dataclass
class RecoveryRecord:
    """One recovery: when, where and why it started, how far it backed off (m)."""

    t_s: float
    x_m: float
    y_m: float
    reason: str
    backed_m: float = 0.0
    done: bool = False


def retrace_path(track_xy_m: np.ndarray, length_m: float) -> np.ndarray:
    """The last ``length_m`` of a track ``(K, 2)`` (oldest first), newest first: the way
    back, thinned to points ``SAMPLE_M`` apart. At least the newest point."""
    t = np.asarray(track_xy_m, dtype=np.float64).reshape(-1, 2)[::-1]
    if not len(t):
        return np.zeros((1, 2))
    out = [t[0]]
    run = 0.0
    for p in t[1:]:
        d = math.dist(p, out[-1])
        if d < SAMPLE_M:
            continue
        out.append(p)
        run += d
        if run >= length_m:
            break
    return np.array(out)


class Recovery:
    """The back-off and re-scan state machine (see the module doc)."""

    def __init__(self, config: RecoveryConfig | None = None) -> None:
        self.config = config or RecoveryConfig()
        self.records: list[RecoveryRecord] = []
        self.phase = ""  # "" (not recovering), "backoff" or "rescan"
        self._t0 = 0.0
        self._path = np.zeros((1, 2))
        self._k = 0  # index of the path point last reached

    @property
    def active(self) -> bool:
        return bool(self.phase)

    @property
    def attempts_left(self) -> int:
        return self.config.max_attempts - len(self.records)

    def start(self, t_s: float, x_m: float, y_m: float, reason: str,
              track_xy_m: np.ndarray | None = None) -> bool:
        """Begin a recovery from ``(x, y)`` (``track_xy_m``: the recent track, oldest first;
        none: straight back); False (and nothing starts) when none is left."""
        if self.active:
            return True
        if self.attempts_left <= 0:
            return False
        self.records.append(RecoveryRecord(t_s, x_m, y_m, reason))
        self.phase = "backoff"
        self._t0 = t_s
        track = np.array([[x_m, y_m]]) if track_xy_m is None else np.vstack(
            [np.asarray(track_xy_m, dtype=np.float64).reshape(-1, 2), [[x_m, y_m]]])
        self._path = retrace_path(track, self.config.backoff_m + LOOKAHEAD_M)
        self._k = 0
        return True

    def step(self, t_s: float, x_m: float, y_m: float, yaw_rad: float,
             clear_behind_m: float) -> tuple[float, float]:
        """The command now (m/s, negative: backwards; rad/s) while backing off, given how far
        behind the footprint is clear; moves to ``rescan`` when the back-off is done."""
        if self.phase != "backoff":
            return 0.0, 0.0
        rec, cfg = self.records[-1], self.config
        rec.backed_m = math.hypot(x_m - rec.x_m, y_m - rec.y_m)
        if (rec.backed_m >= cfg.backoff_m or clear_behind_m < 0.1
                or t_s - self._t0 > cfg.max_s):
            self.phase = "rescan"
            return 0.0, 0.0
        p = self._path
        # Nearest path point from the last one reached on, then one a look-ahead further.
        d = np.hypot(p[self._k:, 0] - x_m, p[self._k:, 1] - y_m)
        self._k += int(np.argmin(d))
        j = self._k
        run = 0.0
        while j + 1 < len(p) and run < LOOKAHEAD_M:
            run += math.dist(p[j], p[j + 1])
            j += 1
        if j == self._k:  # no track behind: straight back
            return -cfg.speed_m_s, 0.0
        tx, ty = p[j]
        # Heading error of the rear (the direction of travel) towards the target.
        err = (math.atan2(ty - y_m, tx - x_m) - (yaw_rad + math.pi) + math.pi) % (
            2.0 * math.pi) - math.pi
        dist = max(math.hypot(tx - x_m, ty - y_m), 1e-6)
        omega = 2.0 * cfg.speed_m_s * math.sin(err) / dist
        omega = max(-cfg.omega_max_rad_s, min(cfg.omega_max_rad_s, omega))
        return -cfg.speed_m_s, omega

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
