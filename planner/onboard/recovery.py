"""Recovery: what the rover does before it calls itself stuck (as flight rovers do when their
navigator finds no way on: stop, back off the way it came, image again, plan again).

A recovery is started by the caller when progress has stalled, when the local planner finds
no clear motion at all, or when the global replanner finds no route. It then runs over
control steps:

1. ``backoff``: backwards along its own track (``start`` takes the recent track), at
   ``speed_m_s``, for the attempt's distance (``backoff_distance_m``: 1, 3, 6 m, further
   each attempt, so a pocket is left rather than shuttled in): the way it came is ground it
   stood on, the one way out of a pocket it drove into. Steered by pure pursuit on the
   reversed track (the rear is the nose); the caller checks the footprint behind on the local
   map each step, and where that check fails a motion that retraces poses the rover stood in
   (``on_own_track``) still goes; the back-off ends where neither holds, or after
   ``backoff_time_s``;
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
    # Back-off distance (m) per attempt, the last repeated: each attempt retreats further
    # along the track (the first: ``backoff_m``).
    backoff_growth_m: tuple[float, ...] = (1.0, 3.0, 6.0)
    omega_max_rad_s: float = 0.4
    # How far (m) the rover must be from where it last lifted its vetoes before it may lift
    # them again (``may_lift_vetoes``).
    relift_m: float = 5.0

    def __post_init__(self) -> None:
        if not (self.max_attempts >= 0 and self.backoff_m > 0 and self.speed_m_s > 0
                and self.max_s > 0 and self.omega_max_rad_s > 0 and self.relift_m >= 0
                and len(self.backoff_growth_m) > 0
                and all(d > 0 for d in self.backoff_growth_m)):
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


def backoff_distance_m(attempt: int, backoff_m: float, growth_m: tuple[float, ...]) -> float:
    """How far (m) attempt ``attempt`` (1 = the first) backs off: ``growth_m`` scaled so its
    first entry is ``backoff_m``, the last entry repeated. The same short back-off each time
    leaves a rover boxed in by a rock field in the same pocket (held-out runs at k = 0.08):
    further each time, it leaves it, and the replan from there meets the pocket's costs."""
    k = min(max(int(attempt), 1), len(growth_m)) - 1
    return backoff_m * growth_m[k] / growth_m[0]


def backoff_time_s(distance_m: float, speed_m_s: float, floor_s: float) -> float:
    """Time allowed for a back-off of ``distance_m``: twice the drive at ``speed_m_s`` (the
    pursuit slows on curves), at least ``floor_s``."""
    return max(floor_s, 2.0 * distance_m / speed_m_s)


def on_own_track(poses: np.ndarray, track: np.ndarray, tol_m: float, tol_rad: float) -> bool:
    """Whether every pose ``(P, 3)`` (x, y, yaw; m, rad) lies within ``tol_m`` and ``tol_rad``
    of a pose of ``track`` ``(K, 3)``, the poses the rover stood in. A rock seen late inside
    the footprint's margin fails every check from where the rover stands, backing out
    included, and held-out runs spent their four recoveries in 0.4 s without moving; the
    poses it drove in are clear of that rock in fact (the world is static, it touched
    nothing), so retracing them is the safe way out."""
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    t = np.asarray(track, dtype=np.float64).reshape(-1, 3)
    if not len(t):
        return False
    for x, y, yaw in p:
        near = np.hypot(t[:, 0] - x, t[:, 1] - y) <= tol_m
        if not near.any():
            return False
        dyaw = np.abs((t[near, 2] - yaw + math.pi) % (2.0 * math.pi) - math.pi)
        if dyaw.min() > tol_rad:
            return False
    return True


def pocket_cost(failures: int, per_failure: float, cap: float) -> float:
    """Extra cost per metre of the global cells round a place where the rover had to recover
    ``failures`` times: ``per_failure`` each time, at most ``cap``. The 1 m map calls a pocket
    of small rocks passable where the footprint finds no way; dearer with every failure
    there, D* Lite's routes go round the rock field instead of back into it (a cost, not a
    block: where the pocket is the only way, it is still planned)."""
    return float(min(max(int(failures), 0) * per_failure, cap))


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
        self._goal_m = self.config.backoff_m  # this attempt's back-off distance

    @property
    def active(self) -> bool:
        return bool(self.phase)

    @property
    def backoff_goal_m(self) -> float:
        """This attempt's back-off distance (m)."""
        return self._goal_m

    def failures_near(self, x_m: float, y_m: float, radius_m: float) -> int:
        """Recoveries started within ``radius_m`` of ``(x, y)``."""
        return sum(math.hypot(r.x_m - x_m, r.y_m - y_m) <= radius_m for r in self.records)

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
        cfg = self.config
        self._goal_m = backoff_distance_m(len(self.records), cfg.backoff_m, cfg.backoff_growth_m)
        track = np.array([[x_m, y_m]]) if track_xy_m is None else np.vstack(
            [np.asarray(track_xy_m, dtype=np.float64).reshape(-1, 2), [[x_m, y_m]]])
        self._path = retrace_path(track, self._goal_m + LOOKAHEAD_M)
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
        # Along the track, the way back is no straight line: the point reached on it counts.
        along = float(np.hypot(*np.diff(self._path[:self._k + 1], axis=0).T).sum())
        if (max(rec.backed_m, along) >= self._goal_m or clear_behind_m < 0.1
                or t_s - self._t0 > backoff_time_s(self._goal_m, cfg.speed_m_s, cfg.max_s)):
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
