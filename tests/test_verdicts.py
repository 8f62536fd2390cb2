"""Every way a drive ends, through the real episode loop and stop rules on real physics: a
mission whose state is constructed to end one way (a route shorter than the requirement, a
time limit below the drive, a tilt limit below the ground's slope, a creeping follower), the
verdict and pass it gets, the campaign cause it maps to, and the command's exit code for it.

The expected pass is worked out here from the report's raw figures (goal reached, odometer
against requirement, contacts), not read from the report's own ``passed``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from planner.core.frames import GridFrame
from planner.onboard.follower import FollowerConfig
from sim.arena import Rocks
from sim.cli.simulate import write_results
from sim.episode import Mission, MissionInputs, SimConfig
from sim.report import VERDICTS
from sim.studies.campaign import cause_of

MPP = 0.5
ROUTE = np.array([[-6.0, 0.0], [6.0, 0.0]])  # 12 m east along a flat (or tilted) strip


def _inputs(requirement_m: float, slope: float = 0.0) -> MissionInputs:
    frame = GridFrame((40, 80), MPP)
    # ``slope`` rises northward (m per m): the rover drives east across it, rolled sideways.
    y = frame.px_to_m(np.stack([np.zeros(frame.rows), np.arange(frame.rows)], -1))[:, 1]
    elev = np.repeat((slope * y)[:, None], frame.cols, axis=1).astype(np.float32)
    z = np.zeros(0)
    return MissionInputs(frame=frame, elevation_m=elev, rocks=Rocks(z, z, z, z),
                         rover_obstacle=np.zeros(frame.shape, bool), waypoints_m=ROUTE,
                         requirement_m=requirement_m, margin_m=0.3)


def _drive(requirement_m: float = 10.0, slope: float = 0.0, **cfg):
    return Mission(_inputs(requirement_m, slope), hidden_rocks=0, config=SimConfig(**cfg)).run()


def _expected_pass(rep) -> bool:
    return (rep.verdict == "goal_reached" and rep.odometer_m >= rep.requirement_m
            and len(rep.collisions) == 0)


@pytest.fixture(scope="module")
def runs():
    creep = dataclasses.replace(FollowerConfig(), v_max_m_s=0.004, v_min_m_s=0.004)
    return {
        "pass": _drive(10.0),
        "short": _drive(550.0),
        "time_limit": _drive(10.0, time_factor=0.1, time_extra_s=0.0),
        "tipped_over": _drive(10.0, slope=0.2, tip_deg=8.0),
        "stuck": _drive(10.0, stuck_s=3.0, stuck_move_m=0.5, follower=creep),
    }


def test_a_drive_to_the_goal_over_the_requirement_passes(runs):
    rep = runs["pass"].report
    assert rep.verdict == "goal_reached", rep.reason
    assert rep.odometer_m > 10.0 and rep.passed and _expected_pass(rep)


def test_a_drive_that_reaches_the_goal_short_of_the_requirement_fails(runs):
    rep = runs["short"].report
    assert rep.verdict == "goal_reached", rep.reason
    assert 10.0 < rep.odometer_m < 14.0  # the 12 m route, driven
    assert not rep.passed and not _expected_pass(rep)
    assert "requirement 550 m" in rep.reason
    assert rep.to_dict()["meets_requirement"] is False


def test_a_drive_over_its_time_limit_ends_there(runs):
    rep = runs["time_limit"].report
    limit_s = 0.1 * 12.0 / FollowerConfig().v_max_m_s  # 0.1x the nominal 24 s drive
    assert rep.verdict == "time_limit", rep.reason
    assert limit_s < rep.sim_time_s < limit_s + 0.2  # one control step past it
    assert rep.odometer_m < 0.5 * 12.0 and not rep.passed


def test_a_rover_tilted_past_its_limit_is_tipped_over(runs):
    rep = runs["tipped_over"].report
    assert rep.verdict == "tipped_over", rep.reason
    # atan(0.2) = 11.3 deg of roll on the slope, over the 8 deg limit
    assert 8.0 < rep.max_tilt_deg < 14.0 and not rep.passed


def test_a_rover_that_makes_no_progress_is_stuck(runs):
    rep = runs["stuck"].report
    assert rep.verdict == "stuck", rep.reason
    assert "moved less than 0.5 m in 3 s" in rep.reason
    # (the rover backs off and retries first: recoveries move it, never towards the goal;
    # the four back-offs retreat 1, 3, 6 and 6 m at 0.15 m/s, 107 s of driving)
    assert 3.0 < rep.sim_time_s < 200.0 and not rep.passed
    assert rep.final_dist_to_goal_m > 0.9 * 12.0


CAUSES = {"pass": "pass", "short": "short", "time_limit": "time_limit",
          "tipped_over": "tipped_over", "stuck": "stuck"}


@pytest.mark.parametrize("name", sorted(CAUSES))
def test_each_verdict_has_its_cause_and_exit_code(runs, name, tmp_path):
    rep = runs[name].report
    assert rep.verdict in VERDICTS
    assert cause_of(rep.verdict, rep.passed) == CAUSES[name]
    code = write_results(SimpleNamespace(mission=runs[name]), tmp_path)
    assert code == (0 if name == "pass" else 1)
    doc = json.loads((tmp_path / "report.json").read_text())
    assert doc["verdict"] == rep.verdict and doc["passed"] == (name == "pass")
    assert math.isclose(doc["odometer_m"], rep.odometer_m, rel_tol=1e-9)


def test_the_reason_blames_the_odometer_only_when_it_fell_short():
    from sim.report import verdict_reason

    # at the requirement exactly a reached goal that failed failed for another reason (contact)
    assert verdict_reason("at goal", True, False, 550.0, 550.0) == "at goal"
    assert verdict_reason("at goal", True, False, 549.9, 550.0).endswith("< requirement 550 m")


def test_a_goal_reached_unmoved_says_so_and_nothing_more():
    from sim.stop_rules import goal_reached

    goal = np.array([3.0, 4.0])
    v = goal_reached((3.5, 4.0), 9.0, goal, 1.5, goal)
    assert v.reason == "within 0.50 m of the planned goal at t = 9.0 s"


def test_each_stop_rule_fires_past_its_bound_not_at_it():
    """The boundaries as documented: within the goal tolerance (inclusive); tilt, stillness
    and elapsed time strictly beyond their limits; progress of at most ``move_m`` is none."""
    from sim import stop_rules as sr

    goal = np.array([0.0, 0.0])
    assert sr.goal_reached((1.5, 0.0), 1.0, goal, 1.5, goal) is not None
    assert sr.goal_reached((1.5 + 1e-9, 0.0), 1.0, goal, 1.5, goal) is None
    sites = np.array([[50.0, 0.0], [10.0, 1.5]])  # a rim site exactly at the tolerance
    v = sr.goal_reached((10.0, 0.0), 1.0, goal, 1.5, goal, sites)
    assert v is not None and np.array_equal(v.site_xy_m, sites[1])
    assert sr.goal_reached((10.0, -1e-9), 1.0, goal, 1.5, goal, sites) is None
    assert sr.tipped_over(0.5, 0.5, (0.0, 0.0), 1.0) is None
    assert sr.tipped_over(0.5 + 1e-12, 0.5, (0.0, 0.0), 1.0).name == "tipped_over"
    assert sr.stuck(0.2, 30.0, 1.0, 30.0, (0.0, 0.0), 30.0) is None
    assert sr.stuck(1.0, 30.1, 1.0, 30.0, (0.0, 0.0), 30.1).name == "stuck"
    assert sr.stuck(1.0 + 1e-9, 30.1, 1.0, 30.0, (0.0, 0.0), 30.1) is None
    assert sr.time_limit(60.0, 60.0, 3.0, (0.0, 0.0), 60.0) is None
    assert sr.time_limit(60.1, 60.0, 3.0, (0.0, 0.0), 60.1).name == "time_limit"
    v = sr.time_limit(60.1, 60.0, 3.0, (0.0, 0.0), 60.1)
    with pytest.raises(dataclasses.FrozenInstanceError):
        v.name = "goal_reached"  # a verdict once given is not rewritten


def test_unsafe_tilt_fires_at_once_unless_a_dwell_is_asked_for():
    from sim.stop_rules import unsafe_tilt

    assert unsafe_tilt(0.5, 0.2, 0.05, (0.0, 0.0), 3.0, over_s=0.5) is not None
    assert unsafe_tilt(0.5, 0.2, 0.05, (0.0, 0.0), 3.0, over_s=0.5, dwell_s=1.0) is None
    assert unsafe_tilt(0.24, 0.2, 0.05, (0.0, 0.0), 3.0, over_s=5.0) is None  # within margin
