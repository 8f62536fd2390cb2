"""The navigation parts of the mission's hooks (``sim.episode.Mission`` mixes them in):

- the route ahead checked with the footprint on the local map at each scan, as a corridor
  (``planner.onboard.local_planner``); where it is blocked the global cell is vetoed and D*
  Lite replans (``planner.onboard.perception``); a goal cut off retargets to the nearest
  reachable rim goal site;
- recovery (``planner.onboard.recovery``): no clear motion, no route, or no progress for
  ``stuck_s`` (the route's next metres vetoed first) starts a back-off along the track and a
  re-scan (a bounded number of times) before it is a verdict;
- driving on: at a rim goal site short of the traverse requirement (replans shortened the
  route), the rover drives on along the rim to a goal site that makes the shortfall up.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from planner.onboard.footprint import arc_pose
from planner.onboard.recovery import may_lift_vetoes, on_own_track, pocket_cost
from sim import stop_rules
from sim.episode_report import _NO_CELLS, _NO_POINTS, _NO_XY, replan_record
from sim.report import Route
from sim.stop_rules import Verdict

BLOCKED_VETO_M = 1.5  # route vetoed ahead of a rover the local planner finds blocked
# Track kept for a back-off: the last 200 s of control steps (the longest back-off, 6 m, at
# its 0.15 m/s is 40 s of driving; the rover may have turned and crept before that).
RETRACE_STEPS = 4000
RETRACE_CHECK_M = 0.4  # the back-off checked this far behind, each step
# Where the check behind fails, the back-off goes on while the next RETRACE_TRACK_M (m; two
# seconds at the back-off's speed, checked again every control step) keeps to the track,
# its poses RETRACE_DS_M apart: a longer stretch of one arc parts from a track that curved.
RETRACE_TRACK_M = 0.15
RETRACE_DS_M = 0.025
# A back-off pose counts as one the rover stood in within these (the squeeze margin; a
# rotation that moves a corner of the footprint by no more than that).
RETRACE_TOL_M = 0.08
RETRACE_TOL_RAD = 0.1
# Round a place where a recovery started, the global cells within POCKET_M cost
# POCKET_COST_PER_FAILURE more per metre for each recovery there, up to POCKET_COST_CAP.
POCKET_M = 3.0
POCKET_COST_PER_FAILURE = 4.0
POCKET_COST_CAP = 16.0
REPLAN_LOG_CELLS = 8  # conflict cells kept in a replan record (the first, in route order)
# On the rim short of the traverse requirement, the rover drives on to a goal site at least
# the shortfall plus this far (m), at most DRIVE_ON_MAX times.
DRIVE_ON_MARGIN_M = 3.0
DRIVE_ON_MAX = 3
# What the footprint check on the route ahead stops at that vetoes the global cell there.
VETO_STATUS = ("obstacle", "too_steep", "tilt")


class MissionNavigation:
    """Replanning, recovery and driving on, for ``sim.episode.Mission`` (its state: the
    perception, follower, recovery, records and messages)."""

    perception: Any
    recovery: Any
    _follower: Any

    def _route_blocked(self, x: float, y: float) -> bool:
        """The route ahead checked with the footprint on the local map (once per scan): the
        poses along it (or beside them: ``LocalPlanner.check_corridor``), and the turn in
        place at each sharp corner. Where an obstacle, too steep ground or too much tilt stops
        it, the global cell there is vetoed. True if a cell was."""
        lp, fol = self.perception.motion, self._follower
        poses = fol.poses_ahead(lp.config.fan_m, lp.config.ds_m)
        if not len(poses):
            return False
        lp.at(x, y)
        i, status = lp.check_corridor(poses)
        bad = [poses[i, :2]] if i >= 0 and status in VETO_STATUS else []
        for cx, cy, h_in, h_out in fol.corners_ahead(lp.config.fan_m):
            turn = (h_out - h_in + math.pi) % (2.0 * math.pi) - math.pi
            if lp.check_turn(cx, cy, h_in, turn)[1] in VETO_STATUS:
                bad.append(np.array([cx, cy]))  # no room to turn there
        return bool(bad) and len(self.perception.veto(np.array(bad))) > 0

    def _drive_on(self, t: float, x: float, y: float, short_m: float) -> bool:
        """At a rim goal site ``short_m`` short of the traverse requirement (replans shortened
        the route): drive on along the rim to a goal site at least that far (plus
        ``DRIVE_ON_MARGIN_M``) in a straight line, the nearest by path cost. False when none
        is reachable or it has done so ``DRIVE_ON_MAX`` times (the goal stands)."""
        per = self.perception
        if self.drive_ons >= DRIVE_ON_MAX or per.drive_on((x, y), short_m + DRIVE_ON_MARGIN_M) \
                is None:
            return False
        self.drive_ons += 1
        res = per.replan((x, y))
        self.replans.append(replan_record(t, x, y, "drive_on", res,
                                          self._follower.length_m - self._follower.progress_m))
        if not res.ok:
            return False
        gx, gy = per.goal_xy_m
        self._message(f"  at the rim {short_m:.1f} m short of the requirement: driving on to "
                      f"the rim goal site at ({gx:.1f}, {gy:.1f}) m")
        self._goal = per.goal_point_m
        self._follower.set_path(res.polyline_xy_m, x, y)
        per.set_route(res.polyline_xy_m)
        self.routes.append(Route(t, res.polyline_xy_m, self._follower.length_m, "drive_on"))
        return True

    def _start_recovery(self, t: float, x: float, y: float, why: str) -> bool:
        """Begin a back-off along the recent track and a re-scan; False when none is left."""
        n = len(self.steps)
        k = max(n - RETRACE_STEPS, 0)
        if not self.recovery.start(t, x, y, why, np.stack([self.steps.x_m[k:n],
                                                           self.steps.y_m[k:n]], axis=1)):
            return False
        self._message(f"  recovery {len(self.recovery.records)} of "
                      f"{self.recovery.config.max_attempts} at ({x:.1f}, {y:.1f}) m: {why}")
        # The pocket it is in costs more on the global map, the more so each time.
        self.perception.penalise((x, y), POCKET_M, pocket_cost(
            self.recovery.failures_near(x, y, POCKET_M), POCKET_COST_PER_FAILURE,
            POCKET_COST_CAP))
        self._scan_at = (x, y, self._now[3], self.n_ctrl)
        return True

    def _retraces(self, x: float, y: float, yaw: float, kappa: float) -> bool:
        """Whether backing ``RETRACE_TRACK_M`` on curvature ``kappa`` keeps to poses of the
        rover's own recent track (``on_own_track``)."""
        n = len(self.steps)
        k = max(n - RETRACE_STEPS, 0)
        st = self.steps
        track = np.stack([st.x_m[k:n], st.y_m[k:n], st.yaw_rad[k:n]], axis=1)
        s = -np.arange(RETRACE_DS_M, RETRACE_TRACK_M + 1e-9, RETRACE_DS_M)
        poses = np.array([arc_pose(x, y, yaw, kappa, float(d)) for d in s])
        return on_own_track(poses, track, RETRACE_TOL_M, RETRACE_TOL_RAD)

    def _after_recoveries(self, verdict: Verdict) -> Verdict:
        n = len(self.recovery.records)
        if not n:
            return verdict
        return Verdict(verdict.name, f"{verdict.reason} (after {n} back-off recoveries)",
                       verdict.where_xy_m, verdict.t_s, verdict.site_xy_m)

    def _recover(self, t: float, x: float, y: float, yaw: float) -> Verdict | None:
        """One control step of a recovery: back up along the track while the footprint is
        clear behind (scanning with the rear pair as it goes), then scan with both pairs and
        replan (the vetoes stay: the way that stopped it is not planned again)."""
        rec, per = self.recovery, self.perception
        if rec.phase == "backoff":
            v, w = rec.step(t, x, y, yaw, math.inf)
            if rec.phase == "backoff":
                # The way back, or the nearest reverse arc clear behind.
                kappa, clear = per.motion.reverse_arc(x, y, yaw, w / v, RETRACE_CHECK_M)
                if clear < RETRACE_CHECK_M and self._retraces(x, y, yaw, w / v):
                    kappa, clear = w / v, RETRACE_CHECK_M  # back over poses it stood in
                v, _ = rec.step(t, x, y, yaw, clear)
                w = v * kappa
            if rec.phase == "backoff":
                sx, sy, _, _ = self._scan_at
                if math.hypot(x - sx, y - sy) >= self._scan_m:
                    self._scan_at = (x, y, yaw, self.n_ctrl)
                    per.stand(x, y, yaw)
                    self._scan(t, x, y, "rear")
                self._cmd = (v, w, self._cmd[2])
                self._rover.drive(v, w)
                return None
        self._rover.hold()
        self._cmd = (0.0, 0.0, self._cmd[2])
        per.stand(x, y, yaw)
        for cam in ("front", "rear"):
            self._scan(t, x, y, cam)
        self._scan_at = (x, y, yaw, self.n_ctrl)
        rec.finish()
        self._anchor = (x, y, t)
        return self._replan(t, x, y, "recovery", _NO_CELLS, _NO_POINTS)

    def _replan(self, t: float, x: float, y: float, why: str, conflict: np.ndarray,
                pts: np.ndarray) -> Verdict | None:
        """Replan from (x, y); retarget when the goal is cut off; follow the new route. With
        no route: a recovery while any is left, else a verdict."""
        per, fol = self.perception, self._follower
        old_rem = fol.length_m - fol.progress_m
        res = per.replan((x, y))
        cells = conflict[:REPLAN_LOG_CELLS]
        self.replans.append(replan_record(
            t, x, y, why, res, old_rem, cells,
            per.grid.rc_to_xy(cells) if len(cells) else _NO_XY, pts))
        if not res.ok and per.retarget((x, y)) is not None:
            # The goal is cut off: aim at the nearest rim goal site still reachable on the
            # rover's map.
            res = per.replan((x, y))
            self.replans.append(replan_record(t, x, y, "goal_retarget", res, old_rem))
            gx, gy = per.goal_xy_m
            self._message(f"  goal cut off: retargeted to the rim goal site at ({gx:.1f}, "
                          f"{gy:.1f}) m, {math.dist(per.goal_xy_m, self.route0[-1]):.1f} m "
                          f"from the planned goal")
        if (not res.ok and may_lift_vetoes(self._lifted_at, (x, y),
                                           self.recovery.config.relift_m)
                and per.clear_vetoes()):
            # Last resort before a recovery: the vetoes may have shut the only way.
            self._lifted_at = (x, y)
            res = per.replan((x, y))
            self.replans.append(replan_record(t, x, y, "vetoes_lifted", res, old_rem))
        verdict = stop_rules.no_route(res.ok, len(per.goal_sites_rc), (x, y), t)
        if verdict is not None:
            if self._start_recovery(t, x, y, "no route"):
                return None
            return self._after_recoveries(verdict)
        self._goal = per.goal_point_m
        fol.set_path(res.polyline_xy_m, x, y)
        per.set_route(res.polyline_xy_m)
        self.routes.append(Route(t, res.polyline_xy_m, fol.length_m, "replan"))
        return None
