"""Pure pursuit on its own: a kinematic unicycle (exact integration of v, omega) follows
polylines; the follower must stay near them, reach the end, turn in place when facing away,
and slow down near the goal."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.core.errors import InputError
from planner.onboard.follower import FollowerConfig, PurePursuit

DT = 0.05  # the mission's control period (20 Hz)


def _seg_dist(p: np.ndarray, line: np.ndarray) -> float:
    a, b = line[:-1], line[1:]
    d = b - a
    t = np.clip(((p - a) * d).sum(1) / np.maximum((d * d).sum(1), 1e-12), 0, 1)
    return float(np.hypot(*(a + t[:, None] * d - p).T).min())


def drive(line: np.ndarray, pose: tuple[float, float, float], cfg: FollowerConfig | None = None,
          t_max: float = 400.0, tol: float = 0.3, skid_m: float = 0.0):
    """Unicycle; ``skid_m`` adds a random shift per step while turning in place (skid steer
    scrubs sideways, so the chassis wanders a few cm as it turns)."""
    f = PurePursuit(line, cfg)
    rng = np.random.default_rng(0)
    x, y, yaw = pose
    track, cmds = [(x, y)], []
    t = 0.0
    while t < t_max and math.hypot(*(line[-1] - (x, y))) > tol:
        c = f.command(x, y, yaw)
        cmds.append(c)
        # Exact unicycle step: arc of curvature omega / v.
        if abs(c.omega_rad_s) < 1e-9:
            x += c.v_m_s * DT * math.cos(yaw)
            y += c.v_m_s * DT * math.sin(yaw)
        else:
            r = c.v_m_s / c.omega_rad_s
            nyaw = yaw + c.omega_rad_s * DT
            x += r * (math.sin(nyaw) - math.sin(yaw))
            y -= r * (math.cos(nyaw) - math.cos(yaw))
            yaw = nyaw
        if c.turning_in_place and skid_m:
            x, y = x + rng.normal(0, skid_m), y + rng.normal(0, skid_m)
        track.append((x, y))
        t += DT
    return np.array(track), cmds, t


def test_l_shape_stays_close_and_reaches_the_end():
    line = np.array([[0.0, 0.0], [20.0, 0.0], [20.0, 15.0]])
    track, cmds, t = drive(line, (0.0, 0.0, 0.0))
    assert math.hypot(*(track[-1] - line[-1])) <= 0.3, "did not reach the end"
    dev = max(_seg_dist(p, line) for p in track)
    assert dev < 0.35, f"left the polyline by {dev:.2f} m"
    # The corner is captured: the track passes within 0.45 m of the vertex.
    assert np.hypot(*(track - line[1]).T).min() < 0.45
    # It turned in place at the corner (skid steer), and never exceeded the speed limit.
    assert any(c.turning_in_place and c.v_m_s == 0.0 for c in cmds)
    assert max(c.v_m_s for c in cmds) <= FollowerConfig().v_max_m_s + 1e-12
    # 35 m at <= 0.5 m/s plus a 90 deg turn: no faster than physics allows, not absurdly slow.
    assert 70.0 <= t <= 120.0


def test_plain_pure_pursuit_cuts_the_corner_more():
    """Without corner capture the same follower cuts the corner: the capture is doing work."""
    line = np.array([[0.0, 0.0], [20.0, 0.0], [20.0, 15.0]])
    cfg = FollowerConfig(corner_deg=179.0, turn_in_place_deg=100.0, resume_deg=60.0)
    track, _, _ = drive(line, (0.0, 0.0, 0.0), cfg)
    assert np.hypot(*(track - line[1]).T).min() > 0.45


def test_turns_in_place_when_facing_away():
    line = np.array([[0.0, 0.0], [10.0, 0.0]])
    f = PurePursuit(line)
    c = f.command(0.0, 0.0, math.pi)  # facing west, route goes east
    assert c.turning_in_place and c.v_m_s == 0.0 and abs(c.omega_rad_s) > 0.3
    track, _, _ = drive(line, (0.0, 0.0, math.pi))
    assert math.hypot(*(track[-1] - line[-1])) <= 0.3
    assert max(_seg_dist(p, line) for p in track) < 0.2


def test_recovers_from_an_offset_start():
    line = np.array([[0.0, 0.0], [30.0, 0.0], [30.0, 30.0], [0.0, 30.0]])
    track, _, _ = drive(line, (0.0, 1.5, 0.0))
    assert math.hypot(*(track[-1] - line[-1])) <= 0.3
    # After converging (first 5 m) it stays within 0.35 m of the route.
    late = track[np.hypot(*(track - line[0]).T) > 5.0]
    assert max(_seg_dist(p, line) for p in late) < 0.35


def test_slows_near_the_goal_and_for_the_caller():
    line = np.array([[0.0, 0.0], [10.0, 0.0]])
    f = PurePursuit(line)
    far = f.command(0.0, 0.0, 0.0)
    assert far.v_m_s == pytest.approx(0.5)
    assert f.command(0.0, 0.0, 0.0, speed_scale=0.5).v_m_s == pytest.approx(0.25)
    near = PurePursuit(line).command(9.0, 0.0, 0.0)
    assert near.v_m_s < 0.5 * far.v_m_s
    assert near.remaining_m == pytest.approx(1.0)


def test_progress_does_not_jump_to_a_later_pass():
    """A route that comes back near itself: the projection must not skip ahead."""
    line = np.array([[0.0, 0.0], [20.0, 0.0], [20.0, 1.0], [0.0, 1.0]])
    f = PurePursuit(line)
    f.command(1.0, 0.3, 0.0)
    assert f.progress_m < 2.0  # nearest point of the *first* leg, not the return leg


def test_bad_polyline_is_an_input_error():
    with pytest.raises(InputError, match=r"polyline"):
        PurePursuit(np.zeros((3, 3)))


def test_hairpin_of_short_legs_does_not_chatter():
    """A U-turn made of short legs (as replans around a rock produce): the rover gets round
    it, and a vertex once reached stays reached: turning in place there shifts a skid-steer
    chassis a few cm, and re-aiming at the vertex when it drifts past the capture radius made
    the rover flip its turn direction for ever (seen in MuJoCo)."""
    line = np.array([[0.0, 10.0], [0.0, 0.0], [-2.0, -1.0], [-9.0, 0.0], [-9.0, 10.0]])
    track, _, _ = drive(line, (0.0, 10.0, -math.pi / 2), t_max=200.0, skid_m=0.02)
    assert math.hypot(*(track[-1] - line[-1])) <= 0.3
    f = PurePursuit(line)
    f.command(0.0, 5.0, -math.pi / 2)
    inside = f.command(0.0, 0.3, -math.pi / 2)  # within the 0.4 m capture radius
    outside = f.command(0.05, 0.42, -1.0)  # drifted just outside it while turning
    assert inside.target_xy != (0.0, 0.0)
    assert math.dist(outside.target_xy, (0.0, 0.0)) > 0.1, "re-aimed at a reached vertex"
