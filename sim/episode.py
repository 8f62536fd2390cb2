"""The simulated mission as a task with hooks (after dm_control's composer ``Task``), and the
small loop that runs it (``run_episode``): a plan's route driven by the MuJoCo rover on the
truth terrain, with the rover's own sensing, local map, footprint-checked motion and D* Lite
replanning, ending in a verdict.

Setup (``Mission.__init__``, stages in ``sim.mission_setup``): crop the truth to the mission
region (the route and every rim goal site), choose the arena's rocks (truth rocks in the
corridor, less the LZ's, plus the hidden rocks put on the route), build the rover's onboard
state (``planner.onboard.perception``) and the world(s) (rock tiles), and set the rover at the
LZ facing the first segment, settled.

The loop (``run_episode``, ``sim.episode_loop``) calls the hooks until a verdict.

Hooks in detail:
- sensing: a hazcam scan (``sim.sensors``) each ``scan_every_m`` of travel or
  ``scan_every_deg`` of turn (at most ``sensor_every`` control steps apart), the front pair
  forward and the rear pair when backing up; at the LZ both before the first move. Every
  point goes into the local map, its new hazard cells into the global map; a cell blocked on
  the route ahead, the footprint not clear on the route ahead (the cell is vetoed), or a
  cross-track error over ``off_route_m`` triggers a D* Lite replan, and a goal cut off a
  retarget to the nearest reachable rim goal site;
- motion: the pure-pursuit follower (``planner.onboard.follower``) proposes, the local
  planner (``planner.onboard.local_planner``) checks it with the rover's footprint on the
  local map and substitutes an arc of its fan or a turn when it is not clear;
- recovery, replanning, retargeting and driving on along the rim: ``sim.episode_nav``;
- stop rules (``sim.stop_rules``, checked at the control rate, contacts included): collision,
  goal reached (any rim goal site within ``goal_tolerance_m``), tipped over (``tip_deg``),
  stuck (no ``stuck_move_m`` of progress in ``stuck_s`` with no recovery left; or no route
  left), time limit (``time_factor`` x the nominal drive + ``time_extra_s``).

The per-control-step path is hot (20 Hz over ~2000 s of sim time): the hooks read the state
as plain floats once, keep it in a tuple, and allocate little unless a scan is due.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from planner.core.errors import InputError
from planner.onboard.follower import PurePursuit
from planner.onboard.footprint import Footprint
from planner.onboard.perception import Perception
from planner.onboard.recovery import Recovery
from sim import stop_rules
from sim.episode_loop import EpisodeTask, _wrap, run_episode
from sim.episode_nav import BLOCKED_VETO_M, MissionNavigation
from sim.episode_report import (
    _NO_CELLS,
    _NO_POINTS,
    MissionResult,
    mission_result,
)
from sim.hidden_rocks import place_hidden_rocks
from sim.mission_inputs import (
    SCENE_TERRAIN,
    MissionInputs,
    inputs_from_plan,
    inputs_from_terrain,
    scene_rocks,
)
from sim.mission_setup import (
    MissionWorlds,
    arena_rocks,
    crop_region,
    reach_m,
    rover_geometry,
)
from sim.report import RayLog, Replan, RockLedger, Route, StepLog
from sim.sim_config import SimConfig
from sim.stop_rules import Verdict
from sim.world import RockTiles

__all__ = ["SCENE_TERRAIN", "EpisodeTask", "Mission", "MissionInputs", "MissionResult",
           "SimConfig", "Verdict", "inputs_from_plan",
           "inputs_from_terrain", "place_hidden_rocks", "rover_geometry", "run_episode",
           "scene_rocks"]

# Step log capacity: the nominal drive at the control rate, with slack for detours and
# slow stretches, and a few rows more (it grows when that is not enough).
STEPLOG_SLACK = 1.5
STEPLOG_EXTRA_ROWS = 64
PROGRESS_EVERY = 0.1  # a progress message at each tenth of the planned length

class Mission(MissionNavigation):
    """One simulated traverse: the setup (``__init__``) and the episode's hooks;
    ``run()`` drives it (``run_episode``) and returns a ``MissionResult``."""

    def __init__(self, inputs: MissionInputs, hidden_rocks: int = 3, seed: int = 0,
                 config: SimConfig | None = None) -> None:
        if hidden_rocks < 0:
            raise InputError(f"--hidden-rocks: expected >= 0, got {hidden_rocks}")
        t0 = time.perf_counter()
        self.cfg = cfg = config or SimConfig()
        self.inputs = inputs
        self.seed = int(seed)
        self.geometry = geo = rover_geometry()
        self.route0 = route = inputs.waypoints_m

        region = crop_region(inputs, cfg.crop_margin_m, geo["wheel_radius_m"])
        self.grid, self.crop_px, self.terrain = region.frame, region.px, region.terrain
        ar = arena_rocks(inputs, region, geo, cfg.corridor_m, cfg.lz_clear_m, hidden_rocks,
                         cfg.hidden_d_m, cfg.hidden_min_end_m, np.random.default_rng(self.seed))
        self.rocks, self.rock_placed, self.placed_arc_m = ar.rocks, ar.placed, ar.placed_arc_m
        self.rock_hidden, self.rock_on_route = ar.hidden, ar.on_route
        self.rocks_cleared_at_lz, self.truth_rocks_in_crop = ar.cleared_at_lz, ar.truth_in_crop

        # The rover's onboard state. On the global map a hazard blocks the cells the rover's
        # centre may not enter at any heading (half-width, footprint margin, half a local
        # cell) and makes those out to its half-diagonal plus the plan's margin dearer; the
        # local planner checks the real footprint.
        self.footprint = Footprint(geo["half_length_m"], geo["half_width_m"],
                                   cfg.footprint_margin_m,
                                   wheel_xy_m=(geo["wheel_x_m"], geo["wheel_y_m"]),
                                   wheel_radius_m=geo["wheel_radius_m"])
        self.inflate_m = geo["half_width_m"] + cfg.footprint_margin_m + 0.5 * cfg.local_map.cell_m
        lz = route[0]
        self.perception = Perception(
            region.prior_obstacle, self.grid, route[-1], self.inflate_m, escape_m=cfg.escape_m,
            goal_slack_m=cfg.goal_slack_m, keep_near_xy_m=route,
            keep_near_cost=cfg.keep_near_cost, keep_near_cap_m=cfg.keep_near_cap_m,
            goal_sites_xy_m=inputs.rim_goals_m,
            soft_m=max(geo["half_diagonal_m"] + inputs.margin_m, self.inflate_m),
            soft_cost=cfg.hazard_soft_cost, footprint=self.footprint, local_map=cfg.local_map,
            local_planner=cfg.local_planner, start_xy_m=(float(lz[0]), float(lz[1])),
            prior_cost=region.prior_cost)
        self.recovery = Recovery(cfg.recovery)

        self.worlds = MissionWorlds(self.terrain, self.rocks, cfg.tile_m,
                                    reach_m(cfg.sensor.range_m, geo["half_diagonal_m"]),
                                    cfg.tile_hysteresis_m, (float(lz[0]), float(lz[1])))
        self.world = self.worlds.world
        seg = route[1] - route[0]
        self.world.place_rover(float(lz[0]), float(lz[1]), math.atan2(seg[1], seg[0]),
                               settle_s=cfg.settle_s)
        self.sensor = self.world.hazard_sensor(cfg.sensor)
        n = self.sensor.n_rays
        self._ray_pick = np.unique(np.linspace(0, n - 1, min(cfg.ray_log_rays, n)).astype(int))
        self.physics_steps_per_control = cfg.control_every
        self._say: Callable[[str], None] | None = None
        self.setup_wall_s = time.perf_counter() - t0

    @property
    def tiles(self) -> RockTiles | None:
        """The ``sim.world.RockTiles`` (None: one world holding every rock)."""
        return self.worlds.tiles

    @property
    def tile_switches(self) -> int:
        return self.worlds.switches

    def nominal_drive_s(self) -> float:
        """The planned length at the follower's full speed (s)."""
        return float(self.inputs.planned_length_m) / self.cfg.follower.v_max_m_s

    def run(self, progress: Callable[[str], None] | None = None) -> MissionResult:
        """Drive to the goal (or until a stop rule fires); ``progress`` gets one-line
        messages (every tenth of the route, retargets, recoveries)."""
        self._say = progress
        return run_episode(self)

    # ---- hooks -----------------------------------------------------------------------------
    def initialize_episode(self) -> None:
        """Fresh records and counters; the rover's first route (the plan); the scans at the
        LZ; the first observation."""
        cfg = self.cfg
        w = self.world
        self._t_wall0 = time.perf_counter()
        self._t0 = w.time_s
        self._rover = w.rover
        self._box = self.worlds.box
        self._follower = PurePursuit(self.route0, cfg.follower)
        self.perception.set_route(self.route0)
        self.routes = [Route(w.time_s, self.route0.copy(), self._follower.length_m, "plan")]
        control_hz = 1.0 / (w.timestep_s * cfg.control_every)
        self.steps = StepLog(int(self.nominal_drive_s() * control_hz * STEPLOG_SLACK)
                             + STEPLOG_EXTRA_ROWS)
        self.rays = RayLog()
        self.replans: list[Replan] = []
        ground = np.atleast_1d(self.terrain.terrain_height_m(self.rocks.x_m, self.rocks.y_m))
        self.ledger = RockLedger(self.rocks, self.rock_hidden, self.rock_placed,
                                 self.rock_on_route, cfg.sensor.range_m, ground,
                                 cfg.sensor.view_class)
        self.time_limit_s = cfg.time_factor * self.nominal_drive_s() + cfg.time_extra_s
        self._planned_m = float(self.inputs.planned_length_m)
        self._goal = self.route0[-1]
        self.odometer_m = 0.0
        self.drive_ons = 0  # goals driven on to from the rim, short of the requirement
        self.max_tilt_rad = 0.0
        self.n_ctrl = self.n_scan = 0
        self._next_report = PROGRESS_EVERY
        self._cmd = (0.0, 0.0, 0.0)  # the last command: v (m/s), omega (rad/s), cross-track (m)
        self._scale = 1.0  # speed factor near hazards, refreshed at each scan
        x, y, z, yaw, tilt, _ = self._rover.state()
        self.start_tilt_deg = math.degrees(tilt)
        self._last_xyz = (x, y, z)
        self._anchor = (x, y, w.time_s)  # where and when progress is measured from (stuck)
        self._lifted_at: tuple[float, float] | None = None  # where the vetoes were last lifted
        # Scans are due on distance or heading change since the last one (or after
        # sensor_every control steps at most): the world is static, so a scan from the same
        # pose sees nothing new. First scan at once.
        self._scan_at = (math.inf, math.inf, yaw, -cfg.sensor_every)
        self._scan_m = cfg.scan_every_m if cfg.scan_every_m > 0 else math.inf  # 0: off
        self._scan_turn_rad = (math.radians(cfg.scan_every_deg) if cfg.scan_every_deg > 0
                               else math.inf)
        self._tip_rad = math.radians(cfg.tip_deg)
        self._unsafe = (math.radians(self.inputs.rated_slope_deg),
                        math.radians(cfg.tilt_margin_deg))
        self._tilt_over_since: float | None = None  # when the tilt last went over that limit
        if cfg.sensing:
            # Before its first move the rover images where it stands: the ground under it is
            # known (it stands there), the front pair sees ahead and the rear pair behind.
            self.perception.stand(x, y, yaw)
            for cam in ("front", "rear") if cfg.lz_rear_scan else ("front",):
                self._scan(w.time_s, x, y, cam)
        self._observe()

    def should_terminate(self) -> Verdict | None:
        """The stop rules, in order (``sim.stop_rules``); a stall starts a recovery while
        any is left."""
        t, x, y, _yaw, tilt, dgoal = self._now
        rv = self._rover
        if rv.touching_rock():
            hits = rv.rock_contacts()
            if hits:
                geom_rock = self.worlds.geom_rock
                return stop_rules.collision(
                    self.ledger.touched(t, x, y, [int(geom_rock[g]) for g in hits]), t)
        cfg = self.cfg
        xy = (x, y)
        per = self.perception
        # Any rim goal site counts; the site lookup is an O(1) mask test unless one is near.
        short_m = float(self.inputs.requirement_m) - self.odometer_m
        # Driving on to make the requirement up, only the goal it drives on to counts until
        # the odometer has it.
        sites = (per.goals.near(xy, cfg.goal_tolerance_m)
                 if not self.drive_ons or short_m <= 0 else None)
        if sites is not None or dgoal <= cfg.goal_tolerance_m:
            v = stop_rules.goal_reached(xy, t, self._goal, cfg.goal_tolerance_m, self.route0[-1],
                                        sites, per.goal_retargets, per.goal_moves)
            if v is not None and not (short_m > 0 and self._drive_on(t, x, y, short_m)):
                return v
        v = stop_rules.tipped_over(tilt, self._tip_rad, xy, t)
        if v is not None:
            return v
        if tilt > self._unsafe[0] + self._unsafe[1]:
            if self._tilt_over_since is None:
                self._tilt_over_since = t
        else:
            self._tilt_over_since = None
        over_s = 0.0 if self._tilt_over_since is None else t - self._tilt_over_since
        v = stop_rules.unsafe_tilt(tilt, *self._unsafe, xy, t, over_s, cfg.tilt_dwell_s)
        if v is not None:
            return v
        ax, ay, at = self._anchor
        moved = math.hypot(x - ax, y - ay)
        if moved > cfg.stuck_move_m:
            self._anchor = (x, y, t)
        else:
            v = stop_rules.stuck(moved, t - at, cfg.stuck_move_m, cfg.stuck_s, xy, t)
            if v is not None:
                if cfg.sensing and self.recovery.attempts_left > 0:
                    # What it could not get past is on the route ahead: veto its next metres
                    # (as when boxed in), so the replan after the back-off goes another way.
                    per.veto(self._follower.poses_ahead(BLOCKED_VETO_M, 0.5 * per.mpp)[:, :2])
                if cfg.sensing and self._start_recovery(t, x, y, "no progress"):
                    return None
                return self._after_recoveries(v)
        return stop_rules.time_limit(t - self._t0, self.time_limit_s, cfg.time_factor, xy, t)

    def before_step(self) -> Verdict | None:
        """Sensing and planning, then the checked command to the wheels."""
        t, x, y, yaw, _tilt, dgoal = self._now
        cfg = self.cfg
        if self.odometer_m >= self._next_report * self._planned_m:
            self._progress(t, dgoal)
        fol, per = self._follower, self.perception
        if not cfg.sensing:
            cmd = fol.command(x, y, yaw, self._scale)
            self._cmd = (cmd.v_m_s, cmd.omega_rad_s, cmd.cross_track_m)
            self._rover.drive(cmd.v_m_s, cmd.omega_rad_s)
            return None
        if self.recovery.active:
            return self._recover(t, x, y, yaw)
        sx, sy, syaw, sctrl = self._scan_at
        scanned = (self.n_ctrl - sctrl >= cfg.sensor_every
                   or math.hypot(x - sx, y - sy) >= self._scan_m
                   or abs(_wrap(yaw - syaw)) >= self._scan_turn_rad)
        conflict, pts, why = _NO_CELLS, _NO_POINTS, ""
        if scanned:
            self._scan_at = (x, y, yaw, self.n_ctrl)
            per.stand(x, y, yaw)
            # The pair looking the way it drives (the rear one when backing up).
            pts = self._scan(t, x, y, "rear" if self._cmd[0] < 0 else "front")
            conflict = per.route_conflict(fol.progress_m)
            if len(conflict):
                why = "detection"
            elif self._route_blocked(x, y):
                why, conflict = "footprint", per.route_conflict(fol.progress_m)
        if not why and abs(self._cmd[2]) > cfg.off_route_m:
            why = "off_route"
        if why:
            verdict = self._replan(t, x, y, why, conflict, pts)
            if verdict is not None or self.recovery.active:
                return verdict
        if scanned:
            # Near-hazard slow-down, refreshed at the sensor rate (cheap enough there).
            self._scale = (cfg.near_obstacle_scale if per.near_detection(
                (x, y), cfg.near_obstacle_m) else 1.0)
        cmd = fol.command(x, y, yaw, self._scale)
        tx, ty = cmd.target_xy
        fc = cfg.follower
        mot = per.motion.filter(x, y, yaw, cmd.v_m_s, cmd.omega_rad_s, cmd.turning_in_place,
                                _wrap(math.atan2(ty - y, tx - x) - yaw), fc.v_max_m_s,
                                fc.omega_max_rad_s, fol.cost_to_go)
        if mot.mode == "blocked":
            self._rover.hold()
            self._cmd = (0.0, 0.0, cmd.cross_track_m)
            # The route cannot be driven from here: veto its next metres, so the replan
            # after the back-off goes another way.
            per.veto(fol.poses_ahead(BLOCKED_VETO_M, 0.5 * per.mpp)[:, :2])
            if self._start_recovery(t, x, y, f"no clear motion ({mot.status})"):
                return None
            return self._after_recoveries(stop_rules.boxed_in(mot.status, (x, y), t))
        self._cmd = (mot.v_m_s, mot.omega_rad_s, cmd.cross_track_m)
        self._rover.drive(mot.v_m_s, mot.omega_rad_s)  # also bounds the wheel servos' windup
        return None

    def after_step(self) -> None:
        self.n_ctrl += 1
        self._observe()

    def report(self, verdict: Verdict, wall_s: float) -> MissionResult:
        """Brake, and build the report (``sim.episode_report``) and the result."""
        self.world.rover.hold()
        return mission_result(self, verdict, wall_s)

    # ---- the parts of the hooks ------------------------------------------------------------
    def _observe(self) -> None:
        """Read the state (plain floats), change tile world if the rover left its tile,
        integrate the odometer and log the step."""
        x, y, z, yaw, tilt, speed = self._rover.state()
        box = self._box
        if not (box[0] <= x <= box[1] and box[2] <= y <= box[3]):
            self._enter_tile(x, y)
        odo = self.odometer_m = self.odometer_m + math.dist((x, y, z), self._last_xyz)
        self._last_xyz = (x, y, z)
        self.max_tilt_rad = max(self.max_tilt_rad, tilt)
        t = self.world.data.time
        goal = self._goal
        dgoal = math.hypot(goal[0] - x, goal[1] - y)
        v, w, cross = self._cmd
        self.steps.append(t, x, y, z, yaw, speed, tilt, odo, dgoal, v, w, cross)
        self._now = (t, x, y, yaw, tilt, dgoal)

    def _enter_tile(self, x: float, y: float) -> None:
        """Move the rover's state into the world of the tile under (x, y)."""
        self.world = self.worlds.enter(x, y)
        self._rover = self.world.rover
        self._box = self.worlds.box
        self.sensor = self.world.hazard_sensor(self.cfg.sensor)

    def _scan(self, t: float, x: float, y: float, camera: str) -> np.ndarray:
        """One scan of a hazcam pair: every point into the rover's maps, rays and the truth
        attribution into the records. Returns the points above the obstacle threshold."""
        cfg = self.cfg
        scan = self.sensor.scan(camera)
        self.n_scan += 1
        self.perception.sense(scan.points_m, (x, y))
        above = scan.hit & (scan.height_above_ground_m > cfg.local_map.step_max_m)
        k = cfg.ray_log_every
        if k == 1 or self.n_scan % k == 1:  # scans 1, k + 1, 2k + 1, ...
            self.rays.add(t, scan.origin_m, scan.points_m[self._ray_pick])
        if self.worlds.n_rocks:
            led, gr = self.ledger, self.worlds.geom_rock
            led.scanned(t, x, y, gr[scan.geom_id[above & scan.is_rock]])
            led.hit(t, gr[scan.geom_id[scan.is_rock]])
            led.viewed(scan.origin_m, scan.cam_rot)
        return scan.points_m[above]

    def _progress(self, t: float, dgoal: float) -> None:
        odo = self.odometer_m
        self._message(f"  t {t:7.1f} s  odometer {odo:7.1f} m "
                      f"({100 * odo / self._planned_m:3.0f} %)  to goal {dgoal:6.1f} m  "
                      f"replans {len(self.replans)}  "
                      f"wall {time.perf_counter() - self._t_wall0:5.1f} s")
        self._next_report += PROGRESS_EVERY

    def _message(self, msg: str) -> None:
        if self._say is not None:
            self._say(msg)
