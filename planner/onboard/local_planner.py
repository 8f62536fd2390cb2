"""The local planner: every control step, the follower's motion is checked with the rover's
footprint against the local map before the wheels get it, and replaced when the check fails
(after GESTALT and Mars 2020's ENav: a small fan of arcs, each scored by the hazards under it
and by the global cost-to-go from where it ends).

``LocalPlanner.filter(pose, command)``:
- a drive on an arc: the arc is checked ``check_m`` ahead (``footprint.sweep_arcs``). Clear:
  the command stands (``follow``). Otherwise the fan (``kappas``, ``fan_m`` long) is swept
  and the arc clear for at least ``min_clear_m`` with the least score wins (``arc``), driven
  at ``arc_speed_scale`` of the top speed. Score: the cost-to-go from the end of its clear
  part (the caller's function of site points: the global route's), plus ``w_short`` per
  metre it is not clear, ``w_turn`` per unit of curvature away from the follower's arc,
  ``w_terrain`` per radian of mean slope (and metre of roughness), and ``w_switch`` when it
  bends the other way from the arc chosen last (no dithering between two gaps). The same
  arcs driven backwards (``reverse_m``, ``w_reverse`` a metre dearer) are candidates too:
  with the route behind and no room to turn in place, a three-point turn (``reverse``);
- a turn in place: the sweep of the footprint through the turn is checked; when it is not
  clear, the turn the other way round; then the fan;
- nothing clear: ``blocked`` (stop; the caller replans on the global map or recovers).

Standing on too-steep ground already (``at``), the rover may drive over ground no steeper than
that under it when it found itself there (plus the plane's scatter), to get off it; ground it
has stood on is never too steep for it (the way back is drivable). Standing where the map
predicts a body tilt over ``tilt_max_deg`` (``escape_tilt_limit``), likewise: motions may go
on ground predicted no more tilted than it was when it found itself there, fixed until it is
back under the limit (never raised from one control step to the next). Standing
with an obstacle inside its margin already (``squeeze``), a smaller margin is, for motions that
end clear of it with the full margin (out of the tight spot, never further in).

So the follower never cuts a corner the check forbids: the arc it would cut on is not clear.
Units: m, s, rad; site frame.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner.core.errors import InputError
from planner.onboard.footprint import (
    CLEAR,
    OBSTACLE,
    STATUS,
    Footprint,
    arc_max_tilt,
    arc_pose,
    first_blocked,
    ground_heights,
    pose_status,
    sweep_arcs,
    sweep_turn,
    wheel_tilt,
)
from planner.onboard.local_map import LocalMap

SQUEEZE_MARGIN_M = 0.08
# The sideways shifts of a route pose tried before the route is called blocked there (m).
CORRIDOR_M = (0.2, -0.2, 0.4, -0.4)
REVERSE_SPEED = 0.5  # backwards at this fraction of the arcs' speed (the rear pair looks back)
# Standing on too-steep ground, ground up to this much steeper than it was under the rover
# when it found itself there is let through (the local plane's own scatter, ~1 deg).
ESCAPE_TOL_RAD = 0.035


def escape_tilt_limit(limit_rad: float, now_rad: float, held_rad: float | None
                      ) -> tuple[float, float | None]:
    """The body-tilt limit (rad) for motions from a pose the map predicts at ``now_rad``, and
    the escape limit to hold from here (None: none). Under ``limit_rad``: the limit, nothing
    held. Over it (it found itself there: the map changed under it, or it slid): ground
    predicted no more tilted than then (plus the plane's scatter, ``ESCAPE_TOL_RAD``), held
    while it stays over; raised only when it stands over the held limit itself (a pose the
    check let through reads worse on a newer map), never because it is near it.

    Recomputing ``now + ESCAPE_TOL_RAD`` every control step instead (as before) was a
    ratchet: from any pose within the tolerance of the limit each step may go 2 deg more
    tilted than the last. Measured in the held-out campaign (scene 71, sun 45, rock k 0.02):
    the map predicted 17.3 deg (the truth geometry 15.7), the limit became 19.3, and in 5 s
    of such steps the rover stood at 20.6 deg predicted (21.3 over the truth wheel contacts;
    the map was within 1 deg of the truth there), with a 23 deg limit, and tilted to 25.0 deg
    turning on it (the body's dynamics above the static tilt: median 2.2, at most 4.8 deg
    over 20 deg)."""
    if now_rad <= limit_rad:
        return limit_rad, None
    if held_rad is None or now_rad > held_rad:
        held_rad = now_rad + ESCAPE_TOL_RAD
    return held_rad, held_rad


DEFAULT_KAPPAS = (0.0, 0.1, -0.1, 0.2, -0.2, 0.35, -0.35, 0.5, -0.5, 0.75, -0.75, 1.0, -1.0,
                  1.5, -1.5, 2.5, -2.5)


@dataclass(frozen=True)
class LocalPlannerConfig:
    """Check lengths (m), the fan (1/m), weights of the arc score, speeds (fraction)."""

    check_m: float = 1.2
    fan_m: float = 2.5
    ds_m: float = 0.1
    kappas: tuple[float, ...] = DEFAULT_KAPPAS
    min_clear_m: float = 0.4
    turn_step_deg: float = 5.0
    arc_speed_scale: float = 0.6
    w_short: float = 1.0
    w_turn: float = 0.3
    w_terrain: float = 2.0
    w_switch: float = 0.5
    reverse_m: float = 1.0
    w_reverse: float = 1.0
    backoff_m: float = 0.8
    # A pose whose body tilt predicted over the wheel contacts exceeds tilt_max_deg is not
    # clear: the rated slope (20 deg) less what the map's heights and the drive's bounce add
    # (a wheel dropping into a hollow at speed overshoots the static tilt). Where the
    # predicted tilt on the next check_m exceeds slow_tilt_deg, drive at rough_speed_scale.
    tilt_max_deg: float = 18.0
    slow_tilt_deg: float = 10.0
    rough_speed_scale: float = 0.5

    def __post_init__(self) -> None:
        if not (self.check_m > 0 and self.fan_m >= self.check_m and 0 < self.ds_m <= 0.5
                and len(self.kappas) >= 3 and 0 < self.min_clear_m <= self.fan_m
                and 0 < self.turn_step_deg <= 30 and 0 < self.arc_speed_scale <= 1
                and min(self.w_short, self.w_turn, self.w_terrain, self.w_switch,
                        self.w_reverse) >= 0
                and self.reverse_m > 0 and self.backoff_m > 0
                and 0 < self.slow_tilt_deg <= self.tilt_max_deg < 90
                and 0 < self.rough_speed_scale <= 1):
            raise InputError(f"local planner: out of range values in {self}")


@dataclass(frozen=True)
class Motion:
    """What the wheels get: forward speed (m/s, negative backwards), yaw rate (rad/s), and
    why: ``mode`` (``follow`` | ``arc`` | ``reverse`` | ``turn`` | ``blocked``), the curvature
    driven (1/m; 0 when turning), how far it was clear (m), and the check's status where it
    stopped."""

    v_m_s: float
    omega_rad_s: float
    mode: str
    kappa: float
    clear_m: float
    status: str


class LocalPlanner:
    """Footprint-checked motion on ``local_map`` for a rover of ``footprint`` (see the
    module doc)."""

    def __init__(self, local_map: LocalMap, footprint: Footprint,
                 config: LocalPlannerConfig | None = None) -> None:
        self.map = local_map
        self.footprint = footprint
        self.config = cfg = config or LocalPlannerConfig()
        # The outlines at half-cell spacing (see planner.onboard.footprint); squeezed: a
        # smaller margin, still wider than the part of a rock's flank too low to be an
        # obstacle cell.
        self._normal = footprint.check_samples(0.5 * local_map.cell_m)
        tight = Footprint(footprint.half_length_m, footprint.half_width_m,
                          min(SQUEEZE_MARGIN_M, footprint.margin_m))
        self._tight = tight.check_samples(0.5 * local_map.cell_m)
        self.samples = self._normal
        self.squeezed = False
        self._kappas = np.asarray(cfg.kappas, dtype=np.float64)
        self._one = np.zeros(1)
        self._clear = np.zeros(len(self._kappas))
        self._status = np.zeros(len(self._kappas), dtype=np.int64)
        self._cost = np.zeros(len(self._kappas))
        self._rclear = np.zeros(len(self._kappas))
        self._rstatus = np.zeros(len(self._kappas), dtype=np.int64)
        self._rcost = np.zeros(len(self._kappas))
        self._c1 = np.zeros(1)
        self._s1 = np.zeros(1, dtype=np.int64)
        self._k1 = np.zeros(1)
        self._turn_step = math.radians(cfg.turn_step_deg)
        self._last_side = 0.0
        self._steep = self._steep_src = local_map.too_steep
        self._steep_key: tuple[int, float | None] = (-1, None)
        self._escape_rad: float | None = None
        self._wheels = np.ascontiguousarray(footprint.wheel_samples())
        self.tilt_max_rad = math.radians(cfg.tilt_max_deg)
        self._tilt = self.tilt_max_rad  # the limit now (raised to get off a tilted pose)
        self._tilt_held: float | None = None  # the escape limit held (escape_tilt_limit)
        self._ground = np.zeros((local_map.n, local_map.n, 4))
        self._ground_key: tuple = ()
        self.counts = {"follow": 0, "arc": 0, "reverse": 0, "turn": 0, "blocked": 0,
                       "squeezed": 0, "slowed": 0}

    def _maps(self) -> tuple:
        m = self.map
        if self._steep_src is not m.too_steep:  # the window moved since ``at``
            self._steep_src = m.too_steep
            self._steep = m.too_steep & ~m.traversed
        cx, cy = m.frame.center_xy_m
        return m.known, m.blocking, self._steep, cx, cy, m.cell_m, self._wheels, \
            self._ground_now(), self._tilt

    def _ground_now(self) -> np.ndarray:
        """The wheel-contact heights of the map (``footprint.ground_heights``), rebuilt when
        the map changed."""
        m = self.map
        if self._ground_key != (m.version, m.frame.center_xy_m):
            self._ground_key = (m.version, m.frame.center_xy_m)
            self._ground = ground_heights(m.z_lo, m.z_hi, m.sensed, m._plane, m.cell_m,
                                          self._ground)
        return self._ground

    def predicted_tilt(self, x: float, y: float, yaw: float) -> float:
        """The body tilt (rad) the map predicts for this pose (``footprint.wheel_tilt``)."""
        cx, cy = self.map.frame.center_xy_m
        return float(wheel_tilt(x, y, yaw, self._wheels, self._ground_now(), cx, cy,
                                self.map.cell_m))

    def _tilt_from(self, x: float, y: float, yaw: float) -> None:
        """Standing where the map predicts a tilt over the limit (it found itself there), a
        motion may go on ground predicted no more tilted than that, to get off it
        (``escape_tilt_limit``)."""
        self._tilt, self._tilt_held = escape_tilt_limit(
            self.tilt_max_rad, self.predicted_tilt(x, y, yaw), self._tilt_held)

    def at(self, x: float, y: float) -> None:
        """The rover is at ``(x, y)``: where it already stands on too-steep ground (a steep
        landing site, say), ground no steeper than it was there is let through, so it can
        drive off it (never onto anything steeper); elsewhere the limit is the map's."""
        m = self.map
        rc = m.cell_of((x, y))
        on_steep = rc is not None and bool(m.too_steep[rc])
        if not on_steep:
            self._escape_rad = None
        elif self._escape_rad is None:  # fixed when it found itself there: no ratchet up
            self._escape_rad = float(m.slope_rad[rc]) + ESCAPE_TOL_RAD
        key = (m.version, self._escape_rad)
        if key == self._steep_key and self._steep_src is m.too_steep:
            return  # nothing changed since the last call
        self._steep_key, self._steep_src = key, m.too_steep
        # Where it has stood it can stand again (the way back is drivable).
        if self._escape_rad is None:
            self._steep = m.too_steep & ~m.traversed
        else:
            self._steep = ((np.nan_to_num(m.slope_rad, nan=0.0) > self._escape_rad)
                           & ~m.traversed)

    def squeeze(self, x: float, y: float, yaw: float) -> bool:
        """Where the rover stands with an obstacle inside its margin already (seen late, or
        the margin's cells quantised onto a rock's edge), every motion would fail the check
        with the margin: check with the smaller ``SQUEEZE_MARGIN_M`` until it is clear again.
        True if squeezed."""
        self.samples = self._normal
        known, obst, steep, cx, cy, cell, wh, zh, tl = self._maps()
        st = pose_status(x, y, yaw, self._normal, known, obst, steep, cx, cy, cell, wh, zh, tl)
        self.squeezed = int(st) == OBSTACLE
        if self.squeezed:
            self.samples = self._tight
            self.counts["squeezed"] += 1
        return self.squeezed

    def check_arc(self, x: float, y: float, yaw: float, kappa: float,
                  length_m: float) -> tuple[float, str]:
        """How far (m) the footprint stays clear driving ``length_m`` (negative: backwards)
        on an arc of curvature ``kappa``, and the status where it stops."""
        known, obst, steep, cx, cy, cell, wh, zh, tl = self._maps()
        self._k1[0] = kappa
        sweep_arcs(x, y, yaw, self._k1, length_m, self.config.ds_m, self.samples, known, obst,
                   steep, self.map.slope_rad, self.map.rough_m, cx, cy, cell, self._c1,
                   self._s1, self._one, wh, zh, tl)
        return float(self._c1[0]), STATUS[int(self._s1[0])]

    def check_turn(self, x: float, y: float, yaw: float, dyaw: float) -> tuple[float, str]:
        """How far (rad) a turn in place by ``dyaw`` stays clear, and the status there."""
        known, obst, steep, cx, cy, cell, wh, zh, tl = self._maps()
        a, st = sweep_turn(x, y, yaw, dyaw, self._turn_step, self.samples, known, obst, steep,
                           cx, cy, cell, wh, zh, tl)
        return float(a), STATUS[int(st)]

    def check_poses(self, poses: np.ndarray) -> tuple[int, str]:
        """The first of the poses ``(P, 3)`` (x, y, yaw; e.g. along the global route) whose
        footprint (with its margin) is not clear and its status; ``(-1, "clear")`` when all
        are."""
        known, obst, steep, cx, cy, cell, wh, zh, _ = self._maps()
        # The route ahead is judged by the rover's limit, not one raised to get off a pose.
        i, st = first_blocked(np.ascontiguousarray(poses, dtype=np.float64), self._normal,
                              known, obst, steep, cx, cy, cell, wh, zh, self.tilt_max_rad)
        return int(i), STATUS[int(st)]

    def check_corridor(self, poses: np.ndarray, offsets_m: tuple[float, ...] = CORRIDOR_M
                       ) -> tuple[int, str]:
        """``check_poses`` on a corridor rather than a line: a pose of the route (a polyline
        of the global grid's cells, which need not run down the middle of a gap) counts as
        blocked only when the footprint is not clear at it nor at any of it shifted sideways
        by ``offsets_m``: where one is, the arcs of the fan can get through. The first pose
        blocked so and its status; ``(-1, "clear")`` when none is."""
        p = np.ascontiguousarray(poses, dtype=np.float64).reshape(-1, 3)
        if not len(p):
            return -1, "clear"
        i, st = self.check_poses(p)
        while i >= 0:
            x, y, h = p[i]
            side = np.array([[x - o * math.sin(h), y + o * math.cos(h), h] for o in offsets_m])
            if all(self.check_poses(side[k:k + 1])[0] == 0 for k in range(len(side))):
                return int(i), st  # every shift is blocked too
            j, st = self.check_poses(p[i + 1:])
            i = -1 if j < 0 else i + 1 + j
        return -1, "clear"

    def pose_clear(self, x: float, y: float, yaw: float) -> bool:
        """True when the footprint at this pose is clear (a zero turn checks the pose)."""
        return self.check_turn(x, y, yaw, 0.0)[1] == "clear"

    def filter(self, x: float, y: float, yaw: float, v_m_s: float, omega_rad_s: float,
               turning: bool, heading_err_rad: float, v_max_m_s: float, omega_max_rad_s: float,
               cost_to_go: Callable[[np.ndarray], np.ndarray]) -> Motion:
        """The motion to drive from pose ``(x, y, yaw)`` given the follower's command (see the
        module doc). ``heading_err_rad``: the turn the follower is making in place (signed);
        ``cost_to_go``: ``(A, 2)`` site points -> ``(A,)`` metres to the goal."""
        self.at(x, y)
        self._tilt_from(x, y, yaw)
        self.squeeze(x, y, yaw)
        return self._slowed(x, y, yaw, self._filter(x, y, yaw, v_m_s, omega_rad_s, turning,
                                                    heading_err_rad, v_max_m_s,
                                                    omega_max_rad_s, cost_to_go))

    def _slowed(self, x: float, y: float, yaw: float, m: Motion) -> Motion:
        """A drive where the tilt predicted on its next ``check_m`` exceeds ``slow_tilt_deg``
        at ``rough_speed_scale`` (a turn in place is not slowed)."""
        cfg = self.config
        if m.v_m_s == 0.0:
            return m
        cx, cy = self.map.frame.center_xy_m
        ell = math.copysign(min(cfg.check_m, max(m.clear_m, cfg.ds_m)), m.v_m_s)
        t = arc_max_tilt(x, y, yaw, m.kappa, ell, cfg.ds_m, self._wheels, self._ground_now(),
                         cx, cy, self.map.cell_m)
        if t <= math.radians(cfg.slow_tilt_deg):
            return m
        self.counts["slowed"] += 1
        k = cfg.rough_speed_scale
        return Motion(m.v_m_s * k, m.omega_rad_s * k, m.mode, m.kappa, m.clear_m, m.status)

    def _filter(self, x: float, y: float, yaw: float, v_m_s: float, omega_rad_s: float,
                turning: bool, heading_err_rad: float, v_max_m_s: float, omega_max_rad_s: float,
                cost_to_go: Callable[[np.ndarray], np.ndarray]) -> Motion:
        cfg = self.config
        if turning:
            a, st = self.check_turn(x, y, yaw, heading_err_rad)
            if st == "clear" and self._escapes(x, y, yaw + heading_err_rad):
                return self._count(Motion(v_m_s, omega_rad_s, "follow", 0.0, a, st))
            other = heading_err_rad - math.copysign(2.0 * math.pi, heading_err_rad)
            b, st2 = self.check_turn(x, y, yaw, other)
            if st2 == "clear" and self._escapes(x, y, yaw + other):
                w = math.copysign(abs(omega_rad_s), other)
                return self._count(Motion(0.0, w, "turn", 0.0, b, st2))
            return self._fan(x, y, yaw, 0.0, v_max_m_s, omega_max_rad_s, cost_to_go,
                             heading_err_rad, st)
        kappa = omega_rad_s / v_m_s if v_m_s > 1e-6 else 0.0
        clear, st = self.check_arc(x, y, yaw, kappa, cfg.check_m)
        if st == "clear" and self._escapes(*arc_pose(x, y, yaw, kappa, clear)):
            return self._count(Motion(v_m_s, omega_rad_s, "follow", kappa, clear, st))
        return self._fan(x, y, yaw, kappa, v_max_m_s, omega_max_rad_s, cost_to_go,
                         heading_err_rad, st)

    def _fan(self, x: float, y: float, yaw: float, kappa_cmd: float, v_max: float,
             omega_max: float, cost_to_go: Callable[[np.ndarray], np.ndarray],
             heading_err: float, why: str) -> Motion:
        cfg = self.config
        known, obst, steep, cx, cy, cell, wh, zh, tl = self._maps()
        sweep_arcs(x, y, yaw, self._kappas, cfg.fan_m, cfg.ds_m, self.samples, known, obst,
                   steep, self.map.slope_rad, self.map.rough_m, cx, cy, cell, self._clear,
                   self._status, self._cost, wh, zh, tl)
        fwd = self._candidates(x, y, yaw, self._clear, cfg.fan_m)
        # Backwards too (a three-point turn where the route is behind and there is no room to
        # turn in place), dearer by w_reverse a metre.
        sweep_arcs(x, y, yaw, self._kappas, -cfg.reverse_m, cfg.ds_m, self.samples, known,
                   obst, steep, self.map.slope_rad, self.map.rough_m, cx, cy, cell,
                   self._rclear, self._rstatus, self._rcost, wh, zh, tl)
        rev = self._candidates(x, y, yaw, self._rclear, cfg.reverse_m, sign=-1.0)
        best: tuple[float, float, float, float, str] | None = None  # score, kappa, ell, sgn, st
        for ok, clear, status, cost, full, sgn in (
                (fwd, self._clear, self._status, self._cost, cfg.fan_m, 1.0),
                (rev, self._rclear, self._rstatus, self._rcost, cfg.reverse_m, -1.0)):
            if not ok.any():
                continue
            k, ell = self._kappas[ok], clear[ok]
            score = (cost_to_go(_arc_ends(x, y, yaw, k, sgn * ell))
                     + cfg.w_short * (full - ell) + cfg.w_turn * np.abs(k - kappa_cmd)
                     + cfg.w_terrain * cost[ok]
                     + cfg.w_switch * ((np.sign(k) * self._last_side) < 0)
                     + (cfg.w_reverse * ell if sgn < 0 else 0.0))
            j = int(np.argmin(score))
            if best is None or score[j] < best[0]:
                best = (float(score[j]), float(k[j]), float(ell[j]), sgn,
                        STATUS[int(status[ok][j])])
        if best is not None:
            _, kap, ell, sgn, st = best
            self._last_side = float(np.sign(kap)) if kap else self._last_side
            v = cfg.arc_speed_scale * v_max * (1.0 if sgn > 0 else REVERSE_SPEED)
            if abs(v * kap) > omega_max:
                v = omega_max / abs(kap)
            v *= sgn
            return self._count(Motion(v, v * kap, "arc" if sgn > 0 else "reverse", kap, ell,
                                      st))
        # No arc gets anywhere: turn in place towards the route where that sweep is clear.
        want = heading_err if abs(heading_err) > 1e-3 else math.pi / 4
        for dyaw in (want, want - math.copysign(2.0 * math.pi, want)):
            step = math.copysign(min(abs(dyaw), math.pi / 4), dyaw)
            a, st = self.check_turn(x, y, yaw, step)
            if st == "clear" and self._escapes(x, y, yaw + step):
                return self._count(Motion(0.0, math.copysign(omega_max, dyaw), "turn", 0.0,
                                          a, st))
        return self._count(Motion(0.0, 0.0, "blocked", 0.0, 0.0, why))

    def _candidates(self, x: float, y: float, yaw: float, clear: np.ndarray, full: float,
                    sign: float = 1.0) -> np.ndarray:
        """Arcs of the fan clear for at least ``min_clear_m`` (and, squeezed, ending out of
        the tight spot); ``sign`` -1: driven backwards."""
        ok = clear >= min(self.config.min_clear_m, full)
        if self.squeezed:
            for a in np.flatnonzero(ok):
                ok[a] = self._escapes(*arc_pose(x, y, yaw, float(self._kappas[a]),
                                                sign * float(clear[a])))
        return ok

    def _escapes(self, x: float, y: float, yaw: float) -> bool:
        """Squeezed, a motion must end where the footprint with its full margin is clear (out
        of the tight spot, not further into it); otherwise any end will do."""
        if not self.squeezed:
            return True
        known, obst, steep, cx, cy, cell, wh, zh, tl = self._maps()
        return int(first_blocked(np.array([[x, y, yaw]]), self._normal, known, obst, steep,
                                 cx, cy, cell, wh, zh, tl)[0]) < 0

    def _count(self, m: Motion) -> Motion:
        self.counts[m.mode] += 1
        return m

    def reverse_arc(self, x: float, y: float, yaw: float, kappa: float,
                    length_m: float) -> tuple[float, float]:
        """The reverse arc to back up on: of curvature ``kappa`` (the way back) or, when that
        is not clear for ``length_m``, the nearest one of the fan that is; ``(curvature,
        clear m)``, the latter 0 when none is clear at all."""
        self.at(x, y)
        self._tilt_from(x, y, yaw)
        self.squeeze(x, y, yaw)
        best = (kappa, 0.0)
        for k in sorted(np.r_[kappa, self._kappas + kappa], key=lambda v: abs(v - kappa)):
            clear = self.check_arc(x, y, yaw, float(k), -length_m)[0]
            if clear >= length_m - 1e-9:
                return float(k), clear
            if clear > best[1]:
                best = (float(k), clear)
        return best

    def backoff_clear_m(self, x: float, y: float, yaw: float, kappa: float = 0.0,
                        length_m: float | None = None) -> float:
        """How far (m, up to ``length_m``, default ``backoff_m``) the rover can back up on an
        arc of curvature ``kappa`` with its footprint clear (squeezed, if it must be)."""
        self.at(x, y)
        self._tilt_from(x, y, yaw)
        self.squeeze(x, y, yaw)
        return self.check_arc(x, y, yaw, kappa, -(length_m or self.config.backoff_m))[0]


def _arc_ends(x: float, y: float, yaw: float, kappa: np.ndarray, s: np.ndarray) -> np.ndarray:
    """End points ``(A, 2)`` of arcs of curvatures ``kappa`` driven ``s`` m from the pose."""
    straight = np.abs(kappa) < 1e-9
    safe = np.where(straight, 1.0, kappa)
    nyaw = yaw + kappa * s
    ex = np.where(straight, x + s * math.cos(yaw), x + (np.sin(nyaw) - math.sin(yaw)) / safe)
    ey = np.where(straight, y + s * math.sin(yaw), y - (np.cos(nyaw) - math.cos(yaw)) / safe)
    return np.stack([ex, ey], axis=1)


__all__ = ["CLEAR", "LocalPlanner", "LocalPlannerConfig", "Motion", "escape_tilt_limit"]
