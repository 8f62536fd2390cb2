"""The body tilt predicted over the wheel contacts (after GESTALT): on a plane it is the
plane's slope at any heading; over a bump under one wheel it is what a rigid four-wheeled
chassis rests at (checked against a brute force over the four wheel triples); a pose on
ground the local map finds neither steep nor a step, but whose wheels would tilt the body
over the limit (a 0.09 m ridge under the front wheels on a 14 deg slope) is not clear, and the
drive towards it slows where the predicted tilt passes ``slow_tilt_deg``. The route ahead
is checked as a corridor: a gap off the line of the route is no block."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from planner.onboard.footprint import Footprint, arc_pose
from planner.onboard.local_map import LocalMap
from planner.onboard.local_planner import (
    ESCAPE_TOL_RAD,
    LocalPlanner,
    LocalPlannerConfig,
    escape_tilt_limit,
)

FP = Footprint(0.5, 0.48, 0.15, wheel_xy_m=(0.35, 0.42), wheel_radius_m=0.15)
WHEELS = np.array([[0.35, 0.42], [0.35, -0.42], [-0.35, 0.42], [-0.35, -0.42]])


def _map(f, ext: float = 6.0, step: float = 0.05) -> LocalMap:
    xs = np.arange(-ext, ext, step)
    gx, gy = np.meshgrid(xs, xs)
    m = LocalMap()
    m.add_points(np.stack([gx.ravel(), gy.ravel(), f(gx, gy).ravel()], axis=1))
    return m


def _rigid_tilt_deg(z: np.ndarray) -> float:
    """Brute force: the rover rests on a triple of wheels with the fourth on or below their
    plane; the worst such plane's tilt."""
    worst = 0.0
    for tri in itertools.combinations(range(4), 3):
        (o,) = set(range(4)) - set(tri)
        p = np.column_stack([WHEELS[list(tri)], z[list(tri)]])
        n = np.cross(p[1] - p[0], p[2] - p[0])
        n = n if n[2] > 0 else -n
        # the fourth wheel's height on the plane
        zo = p[0, 2] - (n[0] * (WHEELS[o, 0] - p[0, 0]) + n[1] * (WHEELS[o, 1] - p[0, 1])) / n[2]
        if z[o] <= zo + 1e-9:
            worst = max(worst, math.degrees(math.atan2(math.hypot(n[0], n[1]), n[2])))
    return worst


@pytest.mark.parametrize("deg", [0.0, 8.0, 15.0])
@pytest.mark.parametrize("yaw_deg", [0.0, 37.0, 90.0])
def test_on_a_plane_the_predicted_tilt_is_its_slope(deg, yaw_deg):
    g = math.tan(math.radians(deg))
    m = _map(lambda x, y: g * (0.6 * x + 0.8 * y))
    lp = LocalPlanner(m, FP)
    assert math.degrees(lp.predicted_tilt(0.3, -0.2, math.radians(yaw_deg))) == pytest.approx(
        deg, abs=0.6)


@pytest.mark.parametrize("wheel", range(4))
def test_a_bump_under_one_wheel_tilts_the_chassis_as_a_rigid_body(wheel):
    """A 0.1 m block under one wheel (under the step limit: no obstacle)."""
    wx, wy = WHEELS[wheel]
    m = _map(lambda x, y: np.where((np.abs(x - wx) < 0.2) & (np.abs(y - wy) < 0.15), 0.1, 0.0))
    z = np.zeros(4)
    z[wheel] = 0.1
    lp = LocalPlanner(m, FP)
    got = math.degrees(lp.predicted_tilt(0.0, 0.0, 0.0))
    assert got == pytest.approx(_rigid_tilt_deg(z), abs=0.3)
    assert got > 6.0  # a wheel 0.1 m up: well off the flat


def _ridge_on_slope(x, y):
    """A 14 deg slope rising to the east, and a 0.09 m ridge 0.5 m wide across it at
    x = 1.35 m."""
    return math.tan(math.radians(14.0)) * x + np.where(np.abs(x - 1.35) < 0.25, 0.09, 0.0)


def test_a_pose_the_wheels_would_tilt_over_the_limit_is_not_clear():
    m = _map(_ridge_on_slope)
    assert not m.obstacle[np.abs(m.frame.rc_to_xy(np.argwhere(np.ones((m.n, m.n))))[:, 1]
                                 .reshape(m.n, m.n)) < 4].any()  # no step
    near = m.cell_of((1.0, 0.0))
    assert not m.too_steep[near]  # nor too steep ground
    lp = LocalPlanner(m, FP)
    # The front wheels on the ridge, the rear ones on the slope: 14 + 7 deg.
    assert math.degrees(lp.predicted_tilt(1.0, 0.0, 0.0)) > 20.0
    assert not lp.pose_clear(1.0, 0.0, 0.0)
    # Driving east up the slope from x = 0: the arc stops short of that pose, for the tilt.
    m.mark_traversed(0.0, 0.0, 0.0, FP.half_length_m, FP.half_width_m)
    clear, status = lp.check_arc(0.0, 0.0, 0.0, 0.0, 1.2)
    assert status == "tilt" and clear < 1.0
    # The same slope without the ridge is clear all the way.
    flat = LocalPlanner(_map(lambda x, y: math.tan(math.radians(14.0)) * x), FP)
    assert flat.check_arc(0.0, 0.0, 0.0, 0.0, 1.2) == (1.2, "clear")


def test_it_slows_where_the_predicted_tilt_passes_the_slow_limit():
    """On the 14 deg slope (over slow_tilt_deg 10) the drive is slowed; on 5 deg it is not."""
    for deg, slowed in ((14.0, True), (5.0, False)):
        g = math.tan(math.radians(deg))
        m = _map(lambda x, y, g=g: g * x)
        m.mark_traversed(0.0, 0.0, 0.0, FP.half_length_m, FP.half_width_m)
        lp = LocalPlanner(m, FP, LocalPlannerConfig())
        mot = lp.filter(0.0, 0.0, 0.0, 0.4, 0.0, False, 0.0, 0.5, 0.6,
                        lambda p: -p[:, 0])
        assert mot.mode == "follow"
        assert mot.v_m_s == pytest.approx(0.4 * (0.5 if slowed else 1.0))


def test_the_route_ahead_is_checked_as_a_corridor():
    """A 1.8 m gap between two rocks (the footprint and its margin need 1.26 m) and a route
    on the grid's cell centres 0.35 m off its middle: the line is blocked, the corridor is
    not; with the gap closed the corridor is blocked too, at the rocks."""
    def rocks(gap_m):
        half = gap_m / 2 + 0.3
        return lambda x, y: np.where((np.hypot(x - 2.0, y - half) < 0.3)
                                     | (np.hypot(x - 2.0, y + half) < 0.3), 0.3, 0.0)

    poses = np.array([[x, 0.35, 0.0] for x in np.arange(0.1, 4.0, 0.1)])
    open_ = LocalPlanner(_map(rocks(1.8)), FP)
    i, st = open_.check_poses(poses)
    assert i >= 0 and st == "obstacle"
    assert open_.check_corridor(poses) == (-1, "clear")
    shut = LocalPlanner(_map(rocks(0.9)), FP)
    j, st2 = shut.check_corridor(poses)
    # the first pose whose footprint and margin (0.65 m ahead) reach the rocks (0.3 m radius)
    assert j >= 0 and st2 == "obstacle" and abs(poses[j, 0] - 2.0) <= 0.65 + 0.3 + 0.2


def test_the_escape_limit_is_held_from_where_it_found_itself_over_the_limit():
    """Under the limit there is no escape (not even the tolerance); over it, the limit is the
    tilt then plus the tolerance, held while it stays over (nearer or further from the
    limit), raised only where it stands over that, released back under the limit."""
    lim, tol = math.radians(18.0), ESCAPE_TOL_RAD
    assert escape_tilt_limit(lim, math.radians(17.3), None) == (lim, None)
    assert escape_tilt_limit(lim, lim, None) == (lim, None)
    over = math.radians(18.5)
    got, held = escape_tilt_limit(lim, over, None)
    assert got == held == pytest.approx(over + tol)
    # Further in (within the held limit), the limit stays: no ratchet of tol a step.
    assert escape_tilt_limit(lim, over + 0.5 * tol, held) == (held, held)
    assert escape_tilt_limit(lim, over - 0.1 * tol, held) == (held, held)
    # Over the held limit itself (a newer map reads it worse): re-anchored there.
    assert escape_tilt_limit(lim, held + 0.01, held)[0] == pytest.approx(held + 0.01 + tol)
    # Back under the limit: released.
    assert escape_tilt_limit(lim, math.radians(17.0), held) == (lim, None)


def test_driving_up_ground_that_steepens_stops_at_the_limit():
    """Ground whose slope grows from 17.3 deg to the east (1.5 deg a metre): stepping along
    what the check lets through, the rover stops where the predicted tilt reaches
    tilt_max_deg (18). The limit recomputed each step as the tilt there plus the tolerance
    was a ratchet of 2 deg a step: it drove on to the map's too-steep ground (20 deg)."""
    a, b = math.radians(17.3), math.radians(1.5) / 2

    def ramp(x, y):
        return np.tan(a + b * x) * x

    m = _map(ramp, ext=6.4)
    lp = LocalPlanner(m, FP)
    pose, worst = (-0.3, 0.0, 0.0), 0.0
    for _ in range(80):
        mot = lp.filter(*pose, 0.4, 0.0, False, 0.0, 0.5, 0.6, lambda p: -p[:, 0])
        step = min(0.1, mot.clear_m)
        if mot.v_m_s <= 0 or step <= 0:
            break
        pose = arc_pose(*pose, mot.kappa, step)
        worst = max(worst, math.degrees(lp.predicted_tilt(*pose)))
    assert 17.0 < worst <= 18.0 + 0.3
