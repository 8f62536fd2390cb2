"""Rover physics on small terrains: braking, straight driving, turning, tilt, rock contact."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.arena import Arena, Rocks, TerrainPatch
from sim.rover import rover_clearance_m
from sim.world import World

N = 65  # 64 x 64 m at 1 m cells


def _slope(deg: float, mpp: float = 1.0) -> np.ndarray:
    """Plane rising to the east at ``deg``."""
    x = (np.arange(N) - (N - 1) / 2) * mpp
    return np.tile(np.tan(np.radians(deg)) * x, (N, 1)).astype(np.float32)


@pytest.fixture(scope="module")
def flat() -> World:
    return World(Arena(TerrainPatch(np.zeros((N, N), np.float32), 1.0)))


@pytest.fixture(scope="module")
def slope10() -> World:
    return World(Arena(TerrainPatch(_slope(10.0), 1.0)))


def _drift_m(world: World, seconds: float) -> float:
    rv = world.rover
    p0 = rv.pose
    world.step(round(seconds / world.timestep_s))
    p1 = rv.pose
    return math.dist((p0.x, p0.y, p0.z), (p1.x, p1.y, p1.z))


def test_holds_still_on_flat_ground(flat):
    flat.place_rover(0.0, 0.0, 0.4, settle_s=1.0)
    assert _drift_m(flat, 10.0) < 1e-3


@pytest.mark.parametrize("yaw", [0.0, math.pi / 2, math.pi])  # facing up, across, down slope
def test_brake_holds_on_10_deg_slope(slope10, yaw):
    rv = slope10.rover
    slope10.place_rover(0.0, 0.0, yaw, settle_s=1.0)
    assert rv.held
    enc0 = rv.encoders.pos_rad
    assert _drift_m(slope10, 10.0) < 3e-3
    # The brake latches the wheels themselves, not just the body.
    np.testing.assert_allclose(rv.encoders.pos_rad, enc0, atol=2e-3)


def test_without_brake_the_rover_rolls_down_the_slope(slope10):
    # The check above can fail: with the wheel servos disabled the same rover rolls away.
    rv = slope10.rover
    m = slope10.model
    saved = m.actuator_gainprm.copy(), m.actuator_biasprm.copy()
    try:
        m.actuator_gainprm[:, 0] = 0.0
        m.actuator_biasprm[:, :3] = 0.0
        slope10.place_rover(0.0, 0.0, 0.0, settle_s=0.0)
        x0 = rv.pose.x
        slope10.step(1000)
        assert rv.pose.x < x0 - 0.5  # rolled downhill (west) by more than half a metre
    finally:
        m.actuator_gainprm[:], m.actuator_biasprm[:] = saved


def test_tilt_reported_on_10_deg_slope(slope10):
    rv = slope10.rover
    slope10.place_rover(3.0, -4.0, 0.7, settle_s=1.0)
    assert math.degrees(rv.tilt_rad) == pytest.approx(10.0, abs=0.5)
    # The IMU agrees: at rest the accelerometer reads lunar g, tilted by the slope.
    acc = rv.imu.accel_m_s2
    assert np.linalg.norm(acc) == pytest.approx(1.62, rel=0.02)
    assert math.degrees(math.acos(acc[2] / np.linalg.norm(acc))) == pytest.approx(10.0, abs=0.5)


def test_flat_ground_has_no_tilt(flat):
    flat.place_rover(0.0, 0.0, 0.0, settle_s=0.5)
    assert math.degrees(flat.rover.tilt_rad) < 0.3
    assert flat.rover.imu.accel_m_s2[2] == pytest.approx(1.62, rel=0.02)


def test_drives_straight_at_commanded_speed(flat):
    rv = flat.rover
    flat.place_rover(-20.0, 0.0, 0.0, settle_s=0.5)
    rv.drive(0.5, 0.0)
    flat.step(400)  # 2 s to get up to speed
    p0, t0, enc0 = rv.pose, flat.time_s, rv.encoders.pos_rad
    flat.step(2000)  # 10 s
    p1, dt = rv.pose, flat.time_s - t0
    speed = math.hypot(p1.x - p0.x, p1.y - p0.y) / dt
    assert speed == pytest.approx(0.5, rel=0.05)
    assert rv.forward_speed_m_s == pytest.approx(0.5, rel=0.05)
    assert abs(math.degrees(p1.yaw - p0.yaw)) < 1.0
    assert abs(p1.y - p0.y) < 0.05
    # Encoders: every wheel turned distance / radius.
    turned = rv.encoders.pos_rad - enc0
    np.testing.assert_allclose(turned, 5.0 / rv.wheel_radius_m, rtol=0.05)
    # And it stops when told to hold.
    rv.hold()
    flat.step(400)
    assert abs(rv.forward_speed_m_s) < 1e-3


def test_reverse_and_heading(flat):
    rv = flat.rover
    flat.place_rover(0.0, 0.0, math.pi / 2, settle_s=0.5)  # facing north
    rv.drive(-0.3, 0.0)
    flat.step(1000)
    p = rv.pose
    assert p.y < -1.0 and abs(p.x) < 0.1  # backed away south


@pytest.mark.parametrize("omega", [0.3, -0.6])
def test_turns_in_place(flat, omega):
    rv = flat.rover
    flat.place_rover(0.0, 0.0, 0.0, settle_s=0.5)
    rv.drive(0.0, omega)
    flat.step(200)
    yaws = [rv.pose.yaw]
    t0 = flat.time_s
    for _ in range(60):
        flat.step(10)
        yaws.append(rv.pose.yaw)
    rate = (np.unwrap(yaws)[-1] - yaws[0]) / (flat.time_s - t0)
    assert math.copysign(1.0, rate) == math.copysign(1.0, omega)
    assert abs(rate) == pytest.approx(abs(omega), rel=0.25)
    assert rv.yaw_rate_rad_s == pytest.approx(omega, rel=0.5)  # instantaneous, noisier
    assert rv.imu.gyro_rad_s[2] == pytest.approx(rv.yaw_rate_rad_s, abs=0.02)  # flat: body z
    p = rv.pose
    assert math.hypot(p.x, p.y) < 0.05  # turned about its centre


def test_rock_contact_reported_when_driven_into_a_rock():
    patch = TerrainPatch(np.zeros((N, N), np.float32), 1.0)
    # Rock 0 dead ahead and taller than the clearance; rock 1 well off to the side.
    rocks = Rocks(x_m=[3.0, 3.0], y_m=[0.0, 6.0], diameter_m=[1.0, 1.0], height_m=[0.6, 0.6])
    world = World(Arena(patch, rocks))
    rv = world.rover
    assert rover_clearance_m() == pytest.approx(rv.clearance_m)
    assert rocks.height_m[0] > rv.clearance_m
    world.place_rover(0.0, 0.0, 0.0, settle_s=0.3)
    assert rv.rock_contacts() == []
    rv.drive(0.4, 0.0)
    touched: set[int] = set()
    for _ in range(150):  # 7.5 s of control at 20 Hz
        rv.drive(0.4, 0.0)
        world.step(10)
        touched.update(rv.rock_contact_indices())
    assert touched == {0}
    assert rv.pose.x < 3.0 - 0.5  # it was stopped by the rock, not driven through it
    assert world.model.geom("rock_0").id in rv.rock_contacts()
    # Told to back off, it reverses away from the rock within a second.
    x_stuck = rv.pose.x
    for _ in range(20):
        rv.drive(-0.3, 0.0)
        world.step(10)
    assert rv.pose.x < x_stuck - 0.1


def test_drives_clear_of_rocks_without_contacts():
    patch = TerrainPatch(np.zeros((N, N), np.float32), 1.0)
    rocks = Rocks(x_m=[3.0, 6.0], y_m=[1.5, -1.5], diameter_m=[0.8, 0.8], height_m=[0.5, 0.5])
    world = World(Arena(patch, rocks))
    rv = world.rover
    world.place_rover(0.0, 0.0, 0.0, settle_s=0.3)
    rv.drive(0.5, 0.0)
    for _ in range(300):  # 15 s
        world.step(10)
        assert rv.rock_contacts() == []
    assert rv.pose.x > 7.0  # past both rocks


def test_wheel_servo_anti_windup(flat):
    # A wheel held back while its servo target runs on (as when torque-limited) must not store
    # the whole lag: each command clamps the target to 0.5 rad of the measured angle.
    rv = flat.rover
    flat.place_rover(0.0, 0.0, 0.0, settle_s=0.2)
    adr = flat.model.actuator("wheel_fl").actadr[0]
    q = flat.data.joint("wheel_fl").qpos[0]
    flat.data.act[adr] = q + 30.0
    rv.drive(0.1, 0.0)
    assert flat.data.act[adr] == pytest.approx(q + 0.5)
