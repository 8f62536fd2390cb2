"""The rover's navigation in MuJoCo, end to end, on small flat sites: a rock between two
waypoints of a straight segment is sensed and driven around with the footprint clear of it; a
0.3 m ledge across the route is a hazard the rover goes round while a 0.1 m one it drives over;
a rover wedged in a pocket of rocks at its landing site backs off, looks again and gets out,
and without recoveries the same rover is stuck."""

from __future__ import annotations

import numpy as np
import pytest

from planner.core.frames import GridFrame
from planner.onboard.recovery import RecoveryConfig
from sim.arena import Rocks
from sim.episode import Mission, MissionInputs, SimConfig

HALF_LENGTH, HALF_WIDTH = 0.5, 0.48  # models/rover.xml over the wheels


def _site(route: np.ndarray, rocks: Rocks, elevation: np.ndarray | None = None,
          shape: tuple[int, int] = (40, 80), mpp: float = 1.0,
          requirement_m: float = 30.0) -> MissionInputs:
    frame = GridFrame(shape, mpp)
    elev = np.zeros(shape, np.float32) if elevation is None else elevation.astype(np.float32)
    return MissionInputs(frame=frame, elevation_m=elev, rocks=rocks,
                         rover_obstacle=np.zeros(shape, bool), waypoints_m=route,
                         requirement_m=requirement_m, margin_m=0.5)


def _rect_disc_gap(x: np.ndarray, y: np.ndarray, yaw: np.ndarray, cx: float, cy: float,
                   r: float) -> np.ndarray:
    """Distance (m) from the rover's rectangle at each pose to a disc (negative: overlap)."""
    dx, dy = cx - x, cy - y
    f = dx * np.cos(yaw) + dy * np.sin(yaw)
    s = -dx * np.sin(yaw) + dy * np.cos(yaw)
    qx, qy = np.maximum(np.abs(f) - HALF_LENGTH, 0.0), np.maximum(np.abs(s) - HALF_WIDTH, 0.0)
    return np.hypot(qx, qy) - r


def test_a_rock_between_two_waypoints_is_driven_around_with_the_footprint_clear():
    """Straight 36 m route; a 0.7 m rock (0.35 m tall) on it half way, not on the rover's
    map. The rover sees it from metres off, goes round it, reaches the goal, and its
    footprint (the chassis over its wheels) never comes within 10 cm of the rock."""
    route = np.array([[-18.0, 0.5], [18.0, 0.5]])
    rock = (0.0, 0.55, 0.7)
    res = Mission(_site(route, Rocks([rock[0]], [rock[1]], [rock[2]], [0.5 * rock[2]])),
                  hidden_rocks=0, seed=0).run()
    rep = res.report
    assert rep.verdict == "goal_reached" and rep.passed and not rep.collisions, rep.reason
    st = res.steps
    gap = _rect_disc_gap(st.x_m, st.y_m, st.yaw_rad, rock[0], rock[1], rock[2] / 2)
    assert gap.min() > 0.10, f"footprint came within {gap.min():.2f} m of the rock"
    det = [d for d in rep.detections if d.rock == 0]
    assert det and det[0].hidden and det[0].on_route and det[0].range_m > 2.5
    k = int(np.argmin(gap))
    assert det[0].t_s < st.t_s[k]
    # It left the straight line to do so (a detour), and came back to it.
    assert np.abs(st.y_m - 0.5).max() > 0.8
    assert abs(st.y_m[-1] - 0.5) < 0.3
    assert rep.contacts["by_visibility"]["seen"] == 0  # touched nothing, seen or not


@pytest.mark.parametrize("height, over", [(0.3, False), (0.1, True)])
def test_a_ledge_above_clearance_is_gone_round_and_a_small_one_driven_over(height, over):
    """A raised band across the route (0 < x < 3 m is ``height`` higher, for 9 m either side
    of the route; 0.25 m cells): a ledge up, then one down. 0.3 m is more than the 0.18 m
    clearance: the rover's map calls the ledges obstacles and the rover goes round the end
    of the band; 0.1 m it drives straight over."""
    mpp = 0.25
    shape = (120, 240)  # 30 x 60 m
    frame = GridFrame(shape, mpp)
    xy = frame.rc_to_xy(np.argwhere(np.ones(shape, bool))).reshape(shape[0], shape[1], 2)
    band = (xy[..., 0] > 0.0) & (xy[..., 0] < 3.0) & (np.abs(xy[..., 1]) < 9.0)
    elev = np.where(band, height, 0.0)
    route = np.array([[-14.0, 0.0], [14.0, 0.0]])
    site = _site(route, Rocks(*(np.zeros(0),) * 4), elev, shape, mpp, requirement_m=20.0)
    res = Mission(site, hidden_rocks=0, seed=0).run()
    rep = res.report
    assert rep.verdict == "goal_reached" and not rep.collisions, rep.reason
    st = res.steps
    if over:
        assert np.abs(st.y_m).max() < 1.0  # straight on
        assert rep.odometer_m < 1.05 * rep.planned_length_m
    else:
        # Round the end of the band: where it crossed it, it was past |y| = 9 m.
        on = (st.x_m > -0.2) & (st.x_m < 3.2)
        assert on.any() and np.all(np.abs(st.y_m[on]) > 9.0)
        assert rep.odometer_m > 1.3 * rep.planned_length_m
        assert rep.navigation["vetoed_cells"] + rep.extra["cells_blocked_by_detection"] > 0


def _pocket() -> MissionInputs:
    """The rover at (0, 0.5) facing east, in a pocket of rocks open behind it: one ahead
    (its edge 0.2 m beyond the front of the footprint and margin), two beside its front
    corners; the route runs straight east through them."""
    rocks = Rocks(x_m=[1.15, 0.25, 0.25], y_m=[0.5, 1.55, -0.55], diameter_m=[0.6, 0.6, 0.6],
                  height_m=[0.3, 0.3, 0.3])
    return _site(np.array([[0.0, 0.5], [20.0, 0.5]]), rocks, requirement_m=15.0)


def test_stuck_recovery_frees_a_rover_wedged_in_a_pocket_of_rocks():
    cfg = SimConfig(lz_clear_m=0.0)  # keep the rocks by the landing site
    res = Mission(_pocket(), hidden_rocks=0, seed=0, config=cfg).run()
    rep = res.report
    assert rep.verdict == "goal_reached" and rep.passed and not rep.collisions, rep.reason
    assert rep.navigation["attempts"] >= 1 and max(rep.navigation["backed_m"]) > 0.3
    st = res.steps
    for i, (x, y, d) in enumerate(zip([1.15, 0.25, 0.25], [0.5, 1.55, -0.55], [0.6] * 3,
                                      strict=True)):
        gap = _rect_disc_gap(st.x_m, st.y_m, st.yaw_rad, x, y, d / 2)
        assert gap.min() > 0.0, f"rock {i}"
    # Without recoveries the same rover is stuck where it stands.
    cfg0 = SimConfig(lz_clear_m=0.0, recovery=RecoveryConfig(max_attempts=0))
    stuck = Mission(_pocket(), hidden_rocks=0, seed=0, config=cfg0).run().report
    assert stuck.verdict == "stuck" and not stuck.passed and stuck.navigation["attempts"] == 0
    # It tried (three-point turns into the pocket's mouth) but never got out of the pocket.
    assert stuck.final_dist_to_goal_m > 18.0


def test_boxed_in_all_round_with_no_recovery_left_is_stuck_on_the_spot():
    ang = np.linspace(0.0, 2.0 * np.pi, 20, endpoint=False)
    rocks = Rocks(1.15 * np.cos(ang), 0.5 + 1.15 * np.sin(ang), np.full(20, 0.5),
                  np.full(20, 0.25))
    site = _site(np.array([[0.0, 0.5], [20.0, 0.5]]), rocks, requirement_m=15.0)
    cfg = SimConfig(lz_clear_m=0.0, recovery=RecoveryConfig(max_attempts=1))
    rep = Mission(site, hidden_rocks=0, seed=0, config=cfg).run().report
    assert rep.verdict == "stuck" and not rep.collisions
    # The cell it stands on stays passable on its global map (it drove there), so the ring
    # may close the map's routes before the footprint check finds no motion: either is stuck.
    assert rep.reason.startswith(("no clear motion for the footprint (",
                                  "no collision-free route to the goal"))
    assert rep.reason.endswith("(after 1 back-off recoveries)")
    assert rep.odometer_m < 0.3 and rep.navigation["attempts"] == 1
