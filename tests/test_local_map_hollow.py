"""A rock in a hollow is an obstacle (the held-out collision, scene 41, sun 30 deg, k 0.08: a
0.38 m rock, 0.19 m tall, half buried at the floor of a 0.15 m hollow of the 1 m heightfield,
on 5 deg ground; the footprint window's plane bridged the hollow and put the rock's top 0.11 m
above it, under the 0.12 m step, and the rover drove its front wheel into it). The hollow alone
is no obstacle, and a plane however steep still is none."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.onboard.footprint import Footprint
from planner.onboard.local_map import LocalMap
from planner.onboard.local_planner import LocalPlanner

RNG = np.random.default_rng(7)
ROCK_XY = (0.5, 0.3)
FP = Footprint(0.5, 0.48, 0.15)


def _ground(x: np.ndarray, y: np.ndarray, dip_m: float) -> np.ndarray:
    """5 deg ground with one post of a 1 m bilinear heightfield lowered by ``dip_m`` (the
    hollow a tent 2 m across), at the rock's place."""
    g = math.tan(math.radians(5.0))
    tent = (np.clip(1 - np.abs(x - ROCK_XY[0]), 0, 1) * np.clip(1 - np.abs(y - ROCK_XY[1]), 0, 1))
    return g * (0.6 * x + 0.8 * y) - dip_m * tent


def _scene(dip_m: float, rock: bool, d_m: float = 0.38, h_m: float = 0.19) -> LocalMap:
    """The hazcam points of the scene (a half-buried ellipsoid, as sim.arena's rocks, centred
    at the ground height under it) in a fresh local map."""
    n = 30_000
    x, y = RNG.uniform(-5, 5, n), RNG.uniform(-5, 5, n)
    z = _ground(x, y, dip_m)
    if rock:
        base = _ground(np.array([ROCK_XY[0]]), np.array([ROCK_XY[1]]), dip_m)[0]
        r2 = ((x - ROCK_XY[0]) ** 2 + (y - ROCK_XY[1]) ** 2) / (d_m / 2) ** 2
        z = np.maximum(z, np.where(r2 < 1, base + h_m * np.sqrt(np.clip(1 - r2, 0, None)),
                                   -np.inf))
    m = LocalMap()
    m.add_points(np.stack([x, y, z], axis=1))
    return m


def _obstacle_xy(m: LocalMap) -> np.ndarray:
    return m.frame.rc_to_xy(np.argwhere(m.obstacle))


@pytest.mark.parametrize("dip_m", [0.0, 0.1, 0.15])
def test_a_rock_in_a_hollow_is_an_obstacle(dip_m):
    m = _scene(dip_m, rock=True)
    xy = _obstacle_xy(m)
    assert len(xy) >= 1
    assert np.all(np.hypot(xy[:, 0] - ROCK_XY[0], xy[:, 1] - ROCK_XY[1]) < 0.3)


@pytest.mark.parametrize("dip_m", [0.1, 0.15, 0.2])
def test_the_hollow_alone_is_no_obstacle(dip_m):
    assert not _scene(dip_m, rock=False).obstacle.any()


def test_the_pose_that_touched_it_is_not_clear():
    """The rover's pose at contact (heading 65 deg, the rock 0.62 m ahead and 0.53 m to the
    right of its centre: under the front right wheel) and the arc it drove into it from 1 m
    back are not clear; the same arc 1 m to the left of it is."""
    m = _scene(0.15, rock=True)
    yaw = math.radians(65.0)
    c, s = math.cos(yaw), math.sin(yaw)
    fx, fy = 0.62, -0.53  # the rock in the body frame at contact
    x, y = ROCK_XY[0] - (c * fx - s * fy), ROCK_XY[1] - (s * fx + c * fy)
    m.mark_traversed(x - c, y - s, yaw, FP.half_length_m, FP.half_width_m)
    lp = LocalPlanner(m, FP)
    assert not lp.pose_clear(x, y, yaw)
    clear, status = lp.check_arc(x - c, y - s, yaw, 0.0, 1.0)
    assert clear < 1.0 and status == "obstacle"
    # One metre to the left of that line the rock is outside the footprint and its margin.
    lx, ly = x - c - s, y - s + c
    assert lp.check_arc(lx, ly, yaw, 0.0, 1.0) == (1.0, "clear")
