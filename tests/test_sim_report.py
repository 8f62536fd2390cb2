"""The report's rules and sections on plain values: the pass rule (goal, odometer, no
contact), the reason it gives, the rock ledger's met/detected/avoided accounting and the
corridor check."""

from __future__ import annotations

import numpy as np
import pytest

from sim.arena import Rocks
from sim.report import (
    PASSED_BY_M,
    RockLedger,
    StepLog,
    corridor_covers_track,
    mission_passed,
    verdict_reason,
)


def test_pass_needs_the_goal_the_odometer_and_no_contact():
    assert mission_passed(True, 560.0, 550.0, 0)
    assert mission_passed(True, 550.0, 550.0, 0)  # the requirement itself is enough
    assert not mission_passed(True, 77.0, 550.0, 0)  # a short drive to the goal is no pass
    assert not mission_passed(False, 600.0, 550.0, 0)
    assert not mission_passed(True, 600.0, 550.0, 1)


def test_reason_says_why_a_reached_goal_failed():
    r = verdict_reason("within 1.0 m of the planned goal", True, False, 77.0, 550.0)
    assert r.endswith("; but odometer 77.0 m < requirement 550 m")
    assert verdict_reason("ok", True, True, 600.0, 550.0) == "ok"
    assert verdict_reason("stuck", False, False, 77.0, 550.0) == "stuck"


def _ledger() -> RockLedger:
    # Rocks 0 and 1 hidden on the route at x = 10 and 30 m; rock 2 mapped beside it.
    rocks = Rocks(np.array([10.0, 30.0, 20.0]), np.array([0.0, 0.0, 5.0]),
                  np.array([1.0, 1.0, 2.0]), np.array([0.5, 0.5, 1.0]))
    return RockLedger(rocks, hidden=np.array([True, True, False]),
                      placed=np.array([True, False, False]),
                      on_route=np.array([True, True, False]), range_m=8.0)


def test_ledger_met_detected_and_avoided():
    led = _ledger()
    led.scanned(1.0, 0.0, 0.0, np.array([-1, -1]))  # 9.5 m from rock 0's edge: not met
    assert np.isnan(led.first_met).all()
    led.scanned(2.0, 3.0, 0.0, np.array([0, 0, -1]))  # rock 0 met (6.5 m) and hit
    led.scanned(3.0, 4.0, 0.0, np.array([0]))  # a second hit is not a new detection
    assert led.first_met[0] == 2.0 and np.isnan(led.first_met[1:]).all()
    assert [d.rock for d in led.detections] == [0] and led.detections[0].t_s == 2.0
    d = led.detections[0]
    assert d.range_m == 6.5 and d.hidden and d.placed and d.on_route
    # The rover ended between the rocks, 25 m from a goal at x = 45 m: rock 0 is behind it
    # (35 m from the goal), rock 1 (15 m) is not.
    goal = np.array([45.0, 0.0])
    h = led.hidden_section(np.array([10.0]), False, 25.0, goal)
    assert h["hidden_on_route"] == 2 and h["met"] == 1 and h["detected"] == 1
    assert h["avoided"] == 1 and h["placed_avoided"] == 1 and h["placed_detected"] == 1
    # Within PASSED_BY_M of rock 1's distance to the goal it is not yet passed; reaching the
    # goal passes everything not touched.
    assert led.hidden_section(np.zeros(0), False, 15.0 - PASSED_BY_M + 0.1, goal)["avoided"] == 1
    assert led.hidden_section(np.zeros(0), True, 1.0, goal)["avoided"] == 2
    c = led.touched(5.0, 9.5, 0.0, [0])
    assert c[0].rock == 0 and c[0].detected_before and c[0].hidden
    assert led.hidden_section(np.zeros(0), True, 1.0, goal)["avoided"] == 1


def test_corridor_covers_the_track_within_its_slack_only():
    route = np.array([[0.0, 0.0], [100.0, 0.0]])
    x = np.linspace(0.0, 100.0, 2001)
    # Corridor 100 m wide, reach 10 m: the track may stray up to 40 m off the route.
    assert corridor_covers_track(x, np.full_like(x, 39.0), route, 100.0, 10.0)
    assert not corridor_covers_track(x, np.full_like(x, 41.0), route, 100.0, 10.0)
    assert corridor_covers_track(np.zeros(0), np.zeros(0), route, 100.0, 10.0)


def test_step_log_grows_and_keeps_its_columns():
    log = StepLog(capacity=16)
    for i in range(40):
        log.append(*(float(i + k) for k in range(12)))
    assert len(log) == 40
    cols = log.arrays()
    assert np.array_equal(cols["t_s"], np.arange(40.0))
    assert np.array_equal(log.cross_track_m, np.arange(40.0) + 11)


def test_tilt_section_times_above_thresholds_and_the_worst_tilt():
    import math

    from sim.arena import TerrainPatch
    from sim.report import Collision, tilt_section

    steps = StepLog(16)
    # 20 Hz: 1 s at 5 deg, 1 s at 12, 0.5 s at 18, 0.5 s at 22 deg (the worst at t = 3.0 s).
    tilts = [5.0] * 20 + [12.0] * 20 + [18.0] * 10 + [22.0] * 10
    for i, a in enumerate(tilts):
        x = 0.1 * i
        steps.append(0.05 * i, x, 0.0, 0.0, 0.0, 0.5, math.radians(a), x, 10.0 - x, 0.5, 0.0, 0.0)
    # A 10 deg plane rising east under the track.
    cols = np.arange(40)
    z = np.tile(np.tan(np.radians(10.0)) * cols * 0.5, (20, 1)).astype(np.float32)
    terrain = TerrainPatch(z, 0.5, (9.75, 0.0))
    sec = tilt_section(steps, [], 20.0, 5.0, terrain, 1.0)
    assert sec["unsafe_above_deg"] == 25.0 and sec["max_deg"] == 22.0
    above = sec["seconds_above_deg"]
    assert above["10"] == pytest.approx(2.0, abs=0.06)
    assert above["15"] == pytest.approx(1.0, abs=0.06)
    assert above["20"] == pytest.approx(0.5, abs=0.06) == sec["seconds_above_rated"]
    w = sec["worst"]
    assert w["on"] == "terrain" and w["t_s"] == pytest.approx(2.5)
    assert w["terrain_slope_deg"] == pytest.approx(10.0, abs=0.01)
    hit = Collision(2.55, 0, 5.0, 0.0, 1.0, 0.5, True, False, [5.0, 0.0])
    assert tilt_section(steps, [hit], 20.0, 5.0)["worst"]["on"] == "rock contact"
