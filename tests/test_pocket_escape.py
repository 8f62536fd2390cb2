"""Getting out of a pocket of rocks (issue 14's held-out failures, boxed in at k = 0.08): the
back-off retreats further each attempt, retraces poses the rover stood in where the footprint
check fails from where it stands, and the pocket grows dearer on the global map with each
recovery there, so D* Lite routes round the rock field instead of back into it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.onboard.perception import Perception
from planner.onboard.recovery import (
    Recovery,
    RecoveryConfig,
    backoff_distance_m,
    backoff_time_s,
    on_own_track,
    pocket_cost,
)
from sim.episode_nav import MissionNavigation
from sim.report import StepLog


def test_the_backoff_distance_escalates_per_attempt_and_then_holds():
    growth = RecoveryConfig().backoff_growth_m
    assert [backoff_distance_m(a, 1.0, growth) for a in (1, 2, 3, 4, 5)] == [1, 3, 6, 6, 6]
    # Scaled by the first back-off: 0.5 m first is 0.5, 1.5, 3 m.
    assert [backoff_distance_m(a, 0.5, growth) for a in (1, 2, 3)] == [0.5, 1.5, 3.0]
    assert backoff_distance_m(0, 1.0, growth) == 1.0  # before any attempt: the first's
    with pytest.raises(InputError):
        RecoveryConfig(backoff_growth_m=())
    with pytest.raises(InputError):
        RecoveryConfig(backoff_growth_m=(1.0, 0.0))


def test_a_longer_backoff_gets_the_time_to_drive_it():
    assert backoff_time_s(1.0, 0.15, 15.0) == 15.0  # the floor
    assert backoff_time_s(6.0, 0.15, 15.0) == pytest.approx(80.0)


def _straight_track(n: int = 400, step_m: float = 0.025) -> np.ndarray:
    """Poses driven east along y = 0 from x = 0 (oldest first), 10 m."""
    x = np.arange(n) * step_m
    return np.stack([x, np.zeros(n), np.zeros(n)], axis=1)


def _drive_recovery(rec: Recovery, track: np.ndarray) -> float:
    """Run one back-off from the end of ``track`` with the rover following the command
    exactly (clear behind); the distance backed (m)."""
    x, y, yaw = track[-1]
    assert rec.start(0.0, x, y, "test", track[:-1, :2])
    t, dt = 0.0, 0.05
    while rec.phase == "backoff":
        v, w = rec.step(t, x, y, yaw, math.inf)
        x, y, yaw = x + v * dt * math.cos(yaw), y + v * dt * math.sin(yaw), yaw + w * dt
        t += dt
        assert t < 200.0
    rec.finish()
    return math.hypot(x - track[-1, 0], y - track[-1, 1])


def test_each_recovery_backs_off_further_along_the_track():
    rec = Recovery(RecoveryConfig())
    track = _straight_track()
    backed = [_drive_recovery(rec, track) for _ in range(3)]
    assert backed[0] == pytest.approx(1.0, abs=0.05)
    assert backed[1] == pytest.approx(3.0, abs=0.05)
    assert backed[2] == pytest.approx(6.0, abs=0.05)
    assert rec.summary()["backed_m"] == pytest.approx(backed, abs=0.01)


def test_a_pose_counts_as_stood_in_only_near_the_track_in_place_and_heading():
    track = _straight_track()
    on = np.array([[5.0, 0.05, 0.05], [4.6, -0.05, -0.05]])
    assert on_own_track(on, track, 0.08, 0.1)
    assert not on_own_track(np.array([[5.0, 0.12, 0.0]]), track, 0.08, 0.1)  # beside it
    assert not on_own_track(np.array([[5.0, 0.0, 0.3]]), track, 0.08, 0.1)  # turned
    assert not on_own_track(np.array([[11.0, 0.0, 0.0]]), track, 0.08, 0.1)  # beyond it
    # One pose off the track is enough to refuse the motion.
    assert not on_own_track(np.vstack([on, [[5.0, 0.2, 0.0]]]), track, 0.08, 0.1)
    assert not on_own_track(on, np.zeros((0, 3)), 0.08, 0.1)
    # Heading wraps: -pi and pi are the same heading.
    back = track.copy()
    back[:, 2] = math.pi
    assert on_own_track(np.array([[5.0, 0.0, -math.pi + 0.01]]), back, 0.08, 0.1)


def test_the_pocket_cost_grows_with_each_failure_there_and_is_capped():
    assert [pocket_cost(n, 4.0, 16.0) for n in range(6)] == [0, 4, 8, 12, 16, 16]
    rec = Recovery(RecoveryConfig())
    rec.start(0.0, 0.0, 0.0, "a")
    rec.finish()
    rec.start(1.0, 1.0, 0.0, "b")
    rec.finish()
    rec.start(2.0, 20.0, 0.0, "c")
    assert rec.failures_near(0.5, 0.0, 3.0) == 2
    assert rec.failures_near(20.0, 0.0, 3.0) == 1


def test_the_learned_cost_marks_the_pocket_cells_and_the_replan_goes_round_it():
    """A straight route east; a pocket penalised on it (radius 3 m, the cost of three
    failures): the cells within 3 m of it, and only those, cost 12 more per metre, D* Lite's
    route now keeps out of it, and lifting the vetoes leaves the learned cost in place."""
    g = GridFrame((41, 81), 1.0, (0.0, 0.0))
    a, b = g.rc_to_xy(np.array([20, 5])), g.rc_to_xy(np.array([20, 75]))
    per = Perception(np.zeros(g.shape, bool), g, b, inflate_m=1.0)
    per.set_route(np.stack([a, b]))
    before = per.costmap()
    first = per.replan(tuple(a))
    centre = g.rc_to_xy(np.array([20, 40]))
    assert np.any(np.all(first.path_rc == [20, 40], axis=1))  # through the pocket
    cells = per.penalise(tuple(centre), 3.0, pocket_cost(3, 4.0, 16.0))
    rr, cc = np.mgrid[0:41, 0:81]
    inside = np.hypot(rr - 20, cc - 40) <= 3.0 + 1e-9
    assert {tuple(c) for c in cells} == {tuple(c) for c in np.argwhere(inside)}
    after = per.costmap()
    assert np.allclose(after[inside] - before[inside], 12.0)
    assert np.array_equal(after[~inside], before[~inside])
    res = per.replan(tuple(a))
    assert res.ok and not inside[res.path_rc[:, 0], res.path_rc[:, 1]].any()
    per.veto(g.rc_to_xy(np.array([[10, 10]])))
    per.clear_vetoes()
    assert np.allclose(per.costmap()[inside] - before[inside], 12.0)


class _Rover:
    def __init__(self) -> None:
        self.commands: list[tuple[float, float]] = []

    def drive(self, v: float, w: float) -> None:
        self.commands.append((v, w))

    def hold(self) -> None:
        self.commands.append((0.0, 0.0))


class _Motion:
    """The local planner where a rock seen late sits inside the footprint's margin: no
    reverse arc is clear at all, not even from where the rover stands."""

    def reverse_arc(self, x: float, y: float, yaw: float, kappa: float,
                    length_m: float) -> tuple[float, float]:
        return kappa, 0.0


class _Boxed(MissionNavigation):
    """The back-off hook of ``sim.episode.Mission`` on a straight track driven east, with the
    footprint check behind failing everywhere."""

    def __init__(self, track: np.ndarray) -> None:
        self.steps = StepLog(len(track) + 16)
        for x, y, yaw in track:
            self.steps.append(0.0, x, y, 0.0, yaw, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self.recovery = Recovery(RecoveryConfig())
        self.perception = type("P", (), {"motion": _Motion()})()
        self._rover = _Rover()
        self._scan_at = (*track[-1], 0)  # scanned where it stands; no scan due on the way
        self._scan_m = math.inf
        self._cmd = (0.0, 0.0, 0.0)
        self.n_ctrl = 0
        self.perception.stand = lambda *a: None
        self._scan = lambda *a: None
        self._replan = lambda *a: None  # the re-scan's replan is not this test's


def test_a_rover_whose_check_behind_fails_backs_off_over_its_own_track_only():
    """Where every reverse arc fails the footprint check from the start (the held-out runs
    spent their four recoveries in 0.4 s without moving), the back-off still drives back
    over the poses the rover came by; turned off its track, it stops and re-scans."""
    track = _straight_track()
    m = _Boxed(track)
    x, y, yaw = track[-1]
    assert m.recovery.start(0.0, x, y, "boxed", track[:-1, :2])
    assert m._recover(0.0, x, y, yaw) is None
    v, w = m._rover.commands[-1]
    assert v < 0 and abs(w) < 1e-6 and m.recovery.phase == "backoff"
    # Driven as commanded, step by step, it backs its full first metre over the track.
    t, px = 0.0, x
    while m.recovery.phase == "backoff" and t < 30.0:
        t += 0.05
        px += 0.05 * m._rover.commands[-1][0]
        m.steps.append(t, px, y, 0.0, yaw, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        m._recover(t, px, y, yaw)
    assert m.recovery.phase == "" and x - px == pytest.approx(1.0, abs=0.02)
    # Turned 0.3 rad off the heading it drove in: the way behind is no pose it stood in.
    m2 = _Boxed(track)
    assert m2.recovery.start(0.0, x, y, "boxed", track[:-1, :2])
    assert m2._recover(0.0, x, y, yaw + 0.3) is None
    assert m2.recovery.phase == "" and m2._rover.commands[-1] == (0.0, 0.0)


def test_cells_the_rover_drove_through_stay_passable_on_the_global_map():
    """A pocket's rocks seen after the rover drove in make the cells it came by lethal (the
    inflation is a bound for any heading): held-out runs then found no route from where
    they stood. Cells it drove through stay passable, dearer; vetoes and the prior still
    block them, and the costmap agrees with ``cost_at``."""
    g = GridFrame((21, 41), 1.0, (0.0, 0.0))
    a, b = g.rc_to_xy(np.array([10, 2])), g.rc_to_xy(np.array([10, 38]))
    per = Perception(np.zeros(g.shape, bool), g, b, inflate_m=1.0, soft_m=2.0, soft_cost=2.0)
    per.set_route(np.stack([a, b]))
    # Driven east from x = -18 to -10 m (stand is called at each scan).
    for x in np.arange(-18.0, -9.9, 0.25):
        per.stand(float(x), float(a[1]), 0.0)
    drove = per.map.driven.copy()
    assert drove[10, 2:11].all() and drove.sum() == 9
    # Rocks beside the track, seen now: cells within 1 m of them would be lethal.
    per.ingest(np.array([[-14.0, a[1] + 0.6], [-30.0, a[1] + 0.6]]))
    assert not per.blocked[10, 6] and per.costmap()[10, 6] == pytest.approx(1.0 + 2.0, abs=0.2)
    assert per.blocked[9, 6]  # beside the track: lethal as before
    # Driving through a cell already lethal frees it.
    per.ingest(np.array([[-9.0, a[1]]]))
    assert per.blocked[10, 11]
    per.stand(-9.0, float(a[1]), 0.0)
    assert not per.blocked[10, 11]
    rc = np.argwhere(np.ones(g.shape, bool))
    assert np.array_equal(per.costmap().ravel(), per.map.cost_at(rc))
    # A veto on a driven cell still blocks it, and lifting it frees it again.
    per.veto(g.rc_to_xy(np.array([[10, 6]])))
    assert per.blocked[10, 6]
    per.clear_vetoes()
    assert not per.blocked[10, 6]
    res = per.replan((-9.0, float(a[1])))
    assert res.ok
