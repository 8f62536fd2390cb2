"""``SimConfig``: the loop rates, stop rules, onboard settings and setup sizes of a simulated
mission (``sim.episode.Mission``). Times s, distances m, angles deg."""

from __future__ import annotations

from dataclasses import dataclass, field

from planner.core.errors import InputError
from planner.onboard.follower import FollowerConfig
from planner.onboard.local_map import LocalMapConfig
from planner.onboard.local_planner import LocalPlannerConfig
from planner.onboard.recovery import RecoveryConfig
from sim.sensors import HazardSensorConfig


@dataclass(frozen=True)
class SimConfig:
    """Loop rates, stop rules and setup sizes. Times s, distances m, angles deg."""

    control_every: int = 10  # physics steps per control step (5 ms each: 20 Hz)
    # Hazcam scans: one each scan_every_m of travel or scan_every_deg of turn, and at least
    # every sensor_every control steps. The 124 deg pair sees 5 m out with a ray every
    # 0.15 m of ground: a scan each 0.25 m refreshes every cell several times before the
    # rover reaches it, and a 10 deg turn keeps most of the view.
    sensor_every: int = 20  # at most 1 s between scans (also when standing still)
    scan_every_m: float = 0.25
    scan_every_deg: float = 10.0
    lz_rear_scan: bool = True  # at the LZ the rear pair images behind the rover too
    ray_log_every: int = 2  # scans per logged ray set (~1 Hz at full speed)
    # Rays kept of each logged scan, evenly spread: what the replay draws (a scan has ~1600).
    ray_log_rays: int = 160
    goal_tolerance_m: float = 1.5
    goal_slack_m: float = 3.0  # a rock found on the goal moves it to a free cell this near
    stuck_s: float = 30.0
    stuck_move_m: float = 1.0
    tip_deg: float = 45.0
    # unsafe_tilt: the tilt exceeds the rover's rated slope (the plan's) by more than this.
    tilt_margin_deg: float = 5.0
    # ... for at least this long (s): shorter is a wheel over a rock, not a slope (stop_rules).
    tilt_dwell_s: float = 1.0
    # Time limit: time_factor x the nominal drive (planned length at full speed) + extra.
    time_factor: float = 3.0
    time_extra_s: float = 60.0
    crop_margin_m: float = 50.0
    # Rocks kept within corridor_m / 2 of the plan. Tiled worlds (tile_m) make a wide corridor
    # cheap: detours in the default traverse took the rover 11.5 m off the plan, and its
    # sensor sees 8 m further.
    corridor_m: float = 100.0
    # Rock tile side (sim.world.RockTiles; 0: one world holding every rock). 25 m tiles hold
    # <= 83 rock geoms in the default traverse (50 m: 175) and cost ~6 ms each to compile.
    tile_m: float = 25.0
    tile_hysteresis_m: float = 2.0
    hidden_d_m: tuple[float, float] = (0.6, 1.2)
    hidden_min_end_m: float = 20.0
    # The lander's site: truth rocks whose edge comes within the rover's half-diagonal plus
    # this of the LZ are left out (the lander would not have set down on them).
    lz_clear_m: float = 0.3
    # The rover's footprint (the chassis over its wheels, models/rover.xml) plus this, every
    # side, in the local planner's checks; on the global map a hazard blocks the cells within
    # the half-width, this margin and half a local cell (the rover's centre may come no
    # nearer at any heading) and makes them dearer out to the half-diagonal plus the plan's
    # margin.
    footprint_margin_m: float = 0.15
    hazard_soft_cost: float = 2.0
    near_obstacle_m: float = 1.5
    near_obstacle_scale: float = 0.6  # speed factor within near_obstacle_m of a hazard
    off_route_m: float = 3.0  # cross-track error that calls for a replan
    # Replans prefer cells near the plan: keep_near_cost per metre at keep_near_cap_m off it
    # and beyond, growing linearly up to there.
    keep_near_cost: float = 0.1
    keep_near_cap_m: float = 10.0
    # A replan from a blocked cell (a detection within the inflation radius of the rover)
    # starts from the nearest free cell within escape_m.
    escape_m: float = 3.0
    settle_s: float = 0.5
    sensing: bool = True  # False: bare physics, follow the original route blind
    follower: FollowerConfig = field(default_factory=FollowerConfig)
    sensor: HazardSensorConfig = field(default_factory=HazardSensorConfig)
    local_map: LocalMapConfig = field(default_factory=LocalMapConfig)
    local_planner: LocalPlannerConfig = field(default_factory=LocalPlannerConfig)
    recovery: RecoveryConfig = field(default_factory=RecoveryConfig)

    def __post_init__(self) -> None:
        if not (self.control_every >= 1 and self.sensor_every >= 1 and self.ray_log_every >= 1
                and self.scan_every_m >= 0 and self.scan_every_deg >= 0
                and self.goal_tolerance_m > 0 and self.stuck_s > 0 and 0 < self.tip_deg < 180
                and self.tilt_margin_deg >= 0 and self.tilt_dwell_s >= 0
                and self.time_factor > 0 and self.crop_margin_m >= 0 and self.corridor_m > 0
                and self.tile_m >= 0 and self.tile_hysteresis_m >= 0
                and 0 < self.hidden_d_m[0] <= self.hidden_d_m[1] and self.lz_clear_m >= 0
                and self.keep_near_cap_m > 0 and self.escape_m >= 0
                and self.footprint_margin_m >= 0 and self.hazard_soft_cost >= 0
                and self.ray_log_rays >= 1):
            raise InputError(f"simulation config: out of range values in {self}")
