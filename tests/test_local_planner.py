"""Footprint-checked motion: the footprint is the rectangle at its heading (not a disc); an
unseen cell is never free to drive on; a blocked follower arc is replaced by a clear arc of
the fan, so a kinematic rover following a route that cuts a corner past a rock never puts its
footprint on it; a turn in place blocked one way turns the other way; boxed in is blocked;
the recovery state machine backs off as far as it may and is bounded."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.core.errors import InputError
from planner.onboard.follower import PurePursuit
from planner.onboard.footprint import Footprint
from planner.onboard.local_map import LocalMap
from planner.onboard.local_planner import LocalPlanner, LocalPlannerConfig
from planner.onboard.recovery import Recovery, RecoveryConfig

FP = Footprint(0.5, 0.48, 0.15)
DT = 0.05


def _ground(ext: float = 6.0, step: float = 0.07, x0: float | None = None,
            rocks: tuple[tuple[float, float, float], ...] = ()) -> np.ndarray:
    """Flat ground points every ``step`` m over ``[x0, ext] x [-ext, ext]`` (``x0``: -6 m),
    with round rocks ``(x, y, radius)`` 0.3 m tall."""
    xs = np.arange(-6.0 if x0 is None else x0, ext, step)
    ys = np.arange(-ext, ext, step)
    gx, gy = np.meshgrid(xs, ys)
    z = np.zeros_like(gx)
    for rx, ry, rr in rocks:
        z[np.hypot(gx - rx, gy - ry) <= rr] = 0.3
    return np.stack([gx.ravel(), gy.ravel(), z.ravel()], axis=1)


def _planner(points: np.ndarray, config: LocalPlannerConfig | None = None) -> LocalPlanner:
    m = LocalMap()
    m.add_points(points)
    m.mark_traversed(0.0, 0.0, 0.0, FP.half_length_m, FP.half_width_m)
    return LocalPlanner(m, FP, config)


def _footprint_hits(x: float, y: float, yaw: float, rx: float, ry: float, rr: float) -> bool:
    """True when the rover's rectangle (no margin) at the pose overlaps a disc."""
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = rx - x, ry - y
    f, lft = dx * c + dy * s, -dx * s + dy * c
    qx = max(abs(f) - FP.half_length_m, 0.0)
    qy = max(abs(lft) - FP.half_width_m, 0.0)
    return math.hypot(qx, qy) < rr


def test_the_footprint_is_a_rectangle_at_its_heading():
    """An obstacle 1 m left of the centre (its cells reach 0.8 m): clear facing east (0.63 m
    half-width with the margin) and north (0.65 m half-length), blocked facing north-east
    (the corner, 0.9 m out, reaches it)."""
    lp = _planner(_ground(rocks=((0.0, 1.0, 0.12),)))
    assert lp.map.obstacle.any()
    assert lp.check_poses(np.array([[0.0, 0.0, 0.0]]))[1] == "clear"
    assert lp.check_poses(np.array([[0.0, 0.0, math.pi / 2]]))[1] == "clear"
    assert lp.check_poses(np.array([[0.0, 0.0, math.pi / 4]]))[1] == "obstacle"
    # A disc of the half-diagonal plus margin would have blocked all three.
    assert FP.circumradius_m > 1.0 - 0.12


def test_an_unseen_cell_is_not_free():
    """Ground sensed only up to x = 1.5 m: driving 1.2 m east runs the chassis front (0.5 m
    ahead of the centre) into unknown cells after about 1 m, and is not clear; with the
    ground sensed further, the same arc is clear."""
    short = _planner(_ground(ext=1.5))
    clear, status = short.check_arc(0.0, 0.0, 0.0, 0.0, 1.2)
    assert status == "unknown" and clear == pytest.approx(1.0, abs=0.15)
    assert short.check_arc(0.0, 0.0, 0.0, 0.0, 0.6)[1] == "clear"
    full = _planner(_ground())
    assert full.check_arc(0.0, 0.0, 0.0, 0.0, 1.2) == (pytest.approx(1.2), "clear")
    # The fan does not pick an arc into the unknown either: every arc it may drive is
    # clear for at least min_clear_m, and it is driven only as far as it is.
    f = PurePursuit(np.array([[0.0, 0.0], [10.0, 0.0]]))
    m = short.filter(0.0, 0.0, 0.0, 0.5, 0.0, False, 0.0, 0.5, 0.6, f.cost_to_go)
    assert m.mode in ("arc", "blocked")
    if m.mode == "arc":
        assert short.check_arc(0.0, 0.0, 0.0, m.kappa, m.clear_m)[1] == "clear"


def test_a_blocked_arc_is_replaced_by_a_clear_one():
    lp = _planner(_ground(rocks=((2.0, 0.0, 0.3),)))
    f = PurePursuit(np.array([[0.0, 0.0], [10.0, 0.0]]))
    assert lp.check_arc(0.0, 0.0, 0.0, 0.0, 1.2)[1] == "obstacle"
    m = lp.filter(0.0, 0.0, 0.0, 0.5, 0.0, False, 0.0, 0.5, 0.6, f.cost_to_go)
    assert m.mode == "arc" and m.kappa != 0.0 and m.clear_m >= lp.config.min_clear_m
    assert lp.check_arc(0.0, 0.0, 0.0, m.kappa, m.clear_m)[1] == "clear"
    assert abs(m.omega_rad_s - m.v_m_s * m.kappa) < 1e-9 and 0 < m.v_m_s <= 0.5


def _step(x: float, y: float, yaw: float, v: float, w: float) -> tuple[float, float, float]:
    """Exact unicycle step of DT."""
    if abs(w) < 1e-9:
        return x + v * DT * math.cos(yaw), y + v * DT * math.sin(yaw), yaw
    nyaw = yaw + w * DT
    r = v / w
    return x + r * (math.sin(nyaw) - math.sin(yaw)), y - r * (math.cos(nyaw) - math.cos(yaw)), nyaw


def _drive(lp: LocalPlanner, route: np.ndarray, pose: tuple[float, float, float],
           t_max: float = 80.0) -> tuple[np.ndarray, list[str]]:
    """A kinematic unicycle following ``route`` with pure pursuit through the local
    planner (the map fixed: it was sensed in full beforehand)."""
    f = PurePursuit(route)
    x, y, yaw = pose
    track, modes = [(x, y, yaw)], []
    t = 0.0
    while t < t_max and math.dist((x, y), route[-1]) > 0.3:
        c = f.command(x, y, yaw)
        tx, ty = c.target_xy
        err = (math.atan2(ty - y, tx - x) - yaw + math.pi) % (2 * math.pi) - math.pi
        m = lp.filter(x, y, yaw, c.v_m_s, c.omega_rad_s, c.turning_in_place, err, 0.5, 0.6,
                      f.cost_to_go)
        modes.append(m.mode)
        if m.mode == "blocked":
            break
        x, y, yaw = _step(x, y, yaw, m.v_m_s, m.omega_rad_s)
        track.append((x, y, yaw))
        t += DT
    return np.array(track), modes


def test_the_follower_does_not_cut_a_corner_the_check_forbids():
    """An L-shaped route bends round a rock at its inside corner, 0.55 m from both legs: plain
    pure pursuit, turning short of the vertex, swings its chassis into the rock; through the
    local planner the rover reaches the end and its footprint never touches it."""
    rock = (4.3, 0.7, 0.15)
    route = np.array([[0.0, 0.0], [5.0, 0.0], [5.0, 5.0]])
    lp = _planner(_ground(ext=9.0, x0=-2.0, rocks=(rock,)))
    plain_hits = False
    f = PurePursuit(route, None)
    x, y, yaw = 0.0, 0.0, 0.0
    for _ in range(1200):  # the same unicycle without the check
        c = f.command(x, y, yaw)
        x, y, yaw = _step(x, y, yaw, c.v_m_s, c.omega_rad_s)
        plain_hits |= _footprint_hits(x, y, yaw, *rock)
    assert plain_hits
    track, modes = _drive(lp, route, (0.0, 0.0, 0.0))
    assert math.dist(track[-1, :2], route[-1]) <= 0.3
    assert not any(_footprint_hits(px, py, pyaw, *rock) for px, py, pyaw in track)
    assert "arc" in modes


def test_no_turn_in_place_into_a_rock_beside_the_rover():
    """Asked to turn 100 deg in place with a rock beside its rear corner (a square footprint
    sweeps nearly its whole circle in such a turn): the turn is refused, and whatever the
    planner does instead is clear."""
    lp = _planner(_ground(rocks=((-0.45, 0.95, 0.1),)))
    f = PurePursuit(np.array([[0.0, 0.0], [-1.0, 6.0]]))
    assert lp.check_turn(0.0, 0.0, 0.0, math.radians(20))[1] == "clear"
    assert lp.check_turn(0.0, 0.0, 0.0, math.radians(100))[1] == "obstacle"
    m = lp.filter(0.0, 0.0, 0.0, 0.0, 0.6, True, math.radians(100), 0.5, 0.6, f.cost_to_go)
    assert m.mode != "follow"
    if m.mode == "arc":
        assert lp.check_arc(0.0, 0.0, 0.0, m.kappa, m.clear_m)[1] == "clear"
    elif m.mode == "turn":
        assert lp.check_turn(0.0, 0.0, 0.0, math.copysign(m.clear_m, m.omega_rad_s))[1] == "clear"


def test_boxed_in_ahead_it_backs_out_and_boxed_in_all_round_it_is_blocked():
    """Rocks ahead and beside, the way behind open: no forward arc or turn is clear, so it
    backs out on a reverse arc that is. Rocks all round: blocked."""
    f = PurePursuit(np.array([[0.0, 0.0], [10.0, 0.0]]))
    front = tuple((1.0 * math.cos(a), 1.0 * math.sin(a), 0.1) for a in np.linspace(-2, 2, 14))
    lp = _planner(_ground(rocks=front))
    assert all(lp.check_arc(0.0, 0.0, 0.0, k, 0.4)[1] != "clear" for k in lp.config.kappas)
    m = lp.filter(0.0, 0.0, 0.0, 0.5, 0.0, False, 0.0, 0.5, 0.6, f.cost_to_go)
    assert m.mode == "reverse" and m.v_m_s < 0 and m.clear_m >= lp.config.min_clear_m
    assert lp.check_arc(0.0, 0.0, 0.0, m.kappa, -m.clear_m)[1] == "clear"
    assert lp.backoff_clear_m(0.0, 0.0, 0.0) == pytest.approx(lp.config.backoff_m)
    ring = tuple((1.0 * math.cos(a), 1.0 * math.sin(a), 0.1)
                 for a in np.linspace(0.0, 2 * math.pi, 24, endpoint=False))
    boxed = _planner(_ground(rocks=ring))
    m = boxed.filter(0.0, 0.0, 0.0, 0.5, 0.0, False, 0.0, 0.5, 0.6, f.cost_to_go)
    assert m.mode == "blocked" and m.v_m_s == 0.0 and m.omega_rad_s == 0.0
    assert boxed.backoff_clear_m(0.0, 0.0, 0.0) < 0.4


def test_recovery_retraces_the_track_then_rescans_and_is_bounded():
    """The back-off follows the way the rover came (here round a left bend), stops where
    the footprint behind is not clear or after its distance, and the attempts are bounded."""
    rec = Recovery(RecoveryConfig(max_attempts=2, backoff_m=1.0, speed_m_s=0.2))
    assert not rec.active and rec.step(0.0, 0.0, 0.0, 0.0, 1.0) == (0.0, 0.0)
    # It came east along y = 0, then bent north to (1, 1), facing north.
    track = np.array([[-2.0, 0.0], [-1.0, 0.0], [0.0, 0.0], [0.7, 0.3], [1.0, 1.0]])
    assert rec.start(10.0, 1.0, 1.0, "no progress", track) and rec.phase == "backoff"
    x, y, yaw, t = 1.0, 1.0, math.pi / 2, 10.0
    while rec.phase == "backoff":
        v, w = rec.step(t, x, y, yaw, 1.0)
        if rec.phase != "backoff":
            break
        assert v == pytest.approx(-0.2)
        x, y, yaw = _step(x, y, yaw, v, w)
        t += DT
    assert rec.records[0].backed_m == pytest.approx(1.0, abs=0.05)
    # Back along the bend: south and west of where it stopped, near the track.
    d = np.hypot(*(track[2:] - [x, y]).T).min()
    assert x < 0.9 and y < 0.5 and d < 0.3
    rec.finish()
    assert not rec.active
    # Nothing clear behind: the back-off ends at once.
    assert rec.start(20.0, 5.0, 5.0, "no route")
    assert rec.step(20.0, 5.0, 5.0, 0.0, 0.05) == (0.0, 0.0) and rec.phase == "rescan"
    rec.finish()
    assert rec.attempts_left == 0 and not rec.start(30.0, 0.0, 0.0, "again")
    assert rec.summary()["attempts"] == 2
    with pytest.raises(InputError):
        RecoveryConfig(backoff_m=0.0)
    with pytest.raises(InputError):
        LocalPlannerConfig(kappas=(0.0,))
