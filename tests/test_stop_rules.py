"""Each stop rule of the episode on plain values: it fires exactly when its condition holds,
with the verdict's name, reason, place and time; and nothing otherwise."""

from __future__ import annotations

import math

import numpy as np

from sim import stop_rules as sr
from sim.report import VERDICTS, Collision

GOAL = np.array([10.0, 0.0])


def test_goal_reached_at_the_goal_within_the_tolerance_only():
    v = sr.goal_reached((9.0, 0.5), 12.5, GOAL, 1.5, GOAL)
    assert v is not None and v.name == "goal_reached" and v.t_s == 12.5
    assert v.where_xy_m == (9.0, 0.5) and np.allclose(v.site_xy_m, GOAL)
    assert v.reason.startswith(f"within {math.hypot(1.0, 0.5):.2f} m of the planned goal")
    assert sr.goal_reached((8.4, 0.0), 1.0, GOAL, 1.5, GOAL) is None  # 1.6 m off
    assert sr.goal_reached((8.6, 0.0), 1.0, GOAL, 1.5, GOAL) is not None  # 1.4 m


def test_goal_reached_at_any_rim_site():
    sites = np.array([[10.0, 0.0], [0.0, 20.0], [3.0, 20.0]])
    near = sr.goal_reached((2.0, 19.5), 3.0, GOAL, 1.5, GOAL, sites)
    assert near is not None and np.allclose(near.site_xy_m, [3.0, 20.0])  # the nearest site
    assert "a rim goal site" in near.reason and f"{math.hypot(7.0, 20.0):.1f} m from" in near.reason
    assert sr.goal_reached((1.5, 17.0), 3.0, GOAL, 1.5, GOAL, sites) is None  # 3.0 m: too far
    assert sr.goal_reached((2.0, 19.5), 3.0, GOAL, 1.5, GOAL, None) is None  # no sites near


def test_goal_reached_says_why_the_goal_moved():
    moved = np.array([10.0, 2.0])
    v = sr.goal_reached((10.0, 2.5), 1.0, moved, 1.5, GOAL, goal_moves=1)
    assert "goal moved 2.0 m off a rock" in v.reason
    v = sr.goal_reached((10.0, 2.5), 1.0, moved, 1.5, GOAL, retargets=2, goal_moves=1)
    assert "retargeted 2x" in v.reason and "goal moved" not in v.reason


def test_collision_names_the_first_rock_touched():
    assert sr.collision([], 4.0) is None
    c = [Collision(4.0, 17, 3.0, 1.0, 0.9, 0.45, True, False, [2.5, 1.0]),
         Collision(4.0, 18, 3.5, 1.0, 0.7, 0.35, False, True, [2.5, 1.0])]
    v = sr.collision(c, 4.0)
    assert v.name == "collision" and v.where_xy_m == (2.5, 1.0) and v.t_s == 4.0
    assert "rock 17 (D 0.90 m, hidden, never seen)" in v.reason


def test_tipped_over_beyond_the_limit_only():
    lim = math.radians(45.0)
    assert sr.tipped_over(math.radians(44.9), lim, (1.0, 2.0), 5.0) is None
    v = sr.tipped_over(math.radians(46.0), lim, (1.0, 2.0), 5.0)
    assert v.name == "tipped_over" and "tilt 46 deg at (1.0, 2.0) m" in v.reason


def test_stuck_needs_both_no_progress_and_the_time():
    assert sr.stuck(0.5, 29.0, 1.0, 30.0, (0.0, 0.0), 100.0) is None  # not long enough
    assert sr.stuck(1.2, 31.0, 1.0, 30.0, (0.0, 0.0), 100.0) is None  # it moved
    v = sr.stuck(0.5, 31.0, 1.0, 30.0, (3.0, 4.0), 100.0)
    assert v.name == "stuck" and "moved less than 1 m in 30 s at (3.0, 4.0) m" in v.reason


def test_time_limit_after_the_limit_only():
    assert sr.time_limit(299.9, 300.0, 3.0, (0.0, 0.0), 310.0) is None
    v = sr.time_limit(300.1, 300.0, 3.0, (0.0, 0.0), 310.0)
    assert v.name == "time_limit" and "300 s (3x the nominal drive)" in v.reason


def test_no_route_and_interrupted():
    assert sr.no_route(True, 8, (0.0, 0.0), 1.0) is None
    v = sr.no_route(False, 8, (1.0, 2.0), 3.0)
    assert v.name == "stuck" and "any of the 8 rim goal sites" in v.reason
    v = sr.interrupted("SIGTERM", (1.0, 2.0), 7.25)
    assert v.name == "interrupted" and v.reason == "interrupted (SIGTERM) at t = 7.2 s"


def test_every_verdict_is_a_known_one():
    c = [Collision(0.0, 0, 0.0, 0.0, 1.0, 0.5, False, False, [0.0, 0.0])]
    made = [sr.collision(c, 0.0), sr.goal_reached((10.0, 0.0), 0.0, GOAL, 1.0, GOAL),
            sr.tipped_over(1.0, 0.5, (0.0, 0.0), 0.0),
            sr.unsafe_tilt(0.5, 0.3, 0.1, (0.0, 0.0), 0.0),
            sr.stuck(0.0, 40.0, 1.0, 30.0, (0.0, 0.0), 0.0),
            sr.time_limit(2.0, 1.0, 3.0, (0.0, 0.0), 0.0),
            sr.no_route(False, 1, (0.0, 0.0), 0.0), sr.interrupted("x", (0.0, 0.0), 0.0)]
    assert {v.name for v in made} == set(VERDICTS)


def test_unsafe_tilt_over_the_rated_slope_by_more_than_the_margin():
    rated, margin = math.radians(20.0), math.radians(5.0)
    assert sr.unsafe_tilt(math.radians(24.9), rated, margin, (1.0, 2.0), 3.0) is None
    assert sr.unsafe_tilt(math.radians(25.0), rated, margin, (1.0, 2.0), 3.0) is None
    v = sr.unsafe_tilt(math.radians(25.3), rated, margin, (1.0, 2.0), 3.0)
    assert v is not None and v.name == "unsafe_tilt" and v.name in VERDICTS
    assert v.where_xy_m == (1.0, 2.0) and v.t_s == 3.0
    assert "tilt 25.3 deg" in v.reason and "rated 20 deg" in v.reason
    assert "(1.0, 2.0) m, t = 3.0 s" in v.reason
    # Apart from the tip-over: a 50 deg tilt is both, and the episode checks tipped_over first.
    assert sr.tipped_over(math.radians(50.0), math.radians(45.0), (0.0, 0.0), 1.0) is not None
    assert sr.unsafe_tilt(math.radians(50.0), rated, margin, (0.0, 0.0), 1.0) is not None


def test_unsafe_tilt_needs_the_tilt_to_last():
    """A rated slope is quasi-static: a wheel over a rock for a moment is not a slope."""
    rated, margin = math.radians(20.0), math.radians(5.0)
    tilt = math.radians(30.0)
    assert sr.unsafe_tilt(tilt, rated, margin, (0.0, 0.0), 5.0, over_s=0.4, dwell_s=1.0) is None
    v = sr.unsafe_tilt(tilt, rated, margin, (0.0, 0.0), 5.0, over_s=1.0, dwell_s=1.0)
    assert v is not None and v.name == "unsafe_tilt"
    # under the limit it never fires, however long
    assert sr.unsafe_tilt(math.radians(24.0), rated, margin, (0.0, 0.0), 5.0, over_s=99.0,
                          dwell_s=1.0) is None


def test_longest_spell_over_the_unsafe_tilt():
    import numpy as np

    from sim.report import _longest_spell_s

    dt = np.array([0.5, 0.5, 0.5, 0.5, 0.5, 0.5])
    over = np.array([True, True, False, True, True, True])
    assert _longest_spell_s(dt, over) == 1.5
    assert _longest_spell_s(dt, np.zeros(6, bool)) == 0.0
