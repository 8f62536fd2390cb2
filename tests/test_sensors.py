"""Hazard sensor: sees rocks in range, not behind a hill, not beyond range; its terrain line
of sight agrees with MuJoCo's own ray casts; it never sees the rover itself."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from planner.core.errors import InputError
from sim.arena import Arena, Rocks, TerrainPatch
from sim.sensors import HazardSensorConfig
from sim.world import World

N = 65


def _grid_x() -> np.ndarray:
    return np.tile(np.arange(N) - (N - 1) / 2, (N, 1))


def _world(elev: np.ndarray, rocks: Rocks | None) -> World:
    world = World(Arena(TerrainPatch(elev.astype(np.float32), 1.0), rocks))
    world.place_rover(0.0, 0.0, 0.0, settle_s=0.3)
    return world


def _rock_seen(world: World, cfg: HazardSensorConfig, threshold_m: float = 0.1) -> bool:
    scan = world.hazard_sensor(cfg).scan()
    return bool(np.any(scan.is_rock & (scan.height_above_ground_m > threshold_m)))


ONE_ROCK = Rocks(x_m=[6.0], y_m=[0.0], diameter_m=[0.8], height_m=[0.5])
WIDE = HazardSensorConfig(fov_deg=40, range_m=10.0, n_rays=21, n_rows=8, vfov_deg=14,
                          pitch_deg=8.0, mount_height_m=0.8)


def test_sees_a_rock_in_range():
    world = _world(np.zeros((N, N)), ONE_ROCK)
    sensor = world.hazard_sensor(WIDE)
    scan = sensor.scan()
    assert scan.is_rock.any()
    rock_id = world.model.geom("rock_0").id
    assert set(scan.geom_id[scan.is_rock]) == {rock_id}
    pts = scan.obstacle_points(0.1)
    assert len(pts) > 0
    # Every obstacle point is on that rock: within its footprint, below its top.
    r_xy = np.hypot(pts[:, 0] - 6.0, pts[:, 1])
    assert np.all(r_xy <= 0.4 + 1e-6)
    assert np.all((pts[:, 2] > 0.1) & (pts[:, 2] <= 0.5 + 1e-6))
    # Distances are consistent with the points.
    hit = scan.hit
    np.testing.assert_allclose(
        np.linalg.norm(scan.points_m[hit] - scan.origin_m, axis=1), scan.dist_m[hit])
    # Mounted at the configured height over flat ground.
    assert scan.origin_m[2] == pytest.approx(0.8, abs=0.01)
    assert sensor.obstacle_points(0.1).shape[1] == 3


def test_flat_ground_gives_no_obstacles_and_rover_is_invisible():
    world = _world(np.zeros((N, N)), None)
    cfg = HazardSensorConfig(fov_deg=360, range_m=6.0, n_rays=72, n_rows=6, vfov_deg=60,
                             pitch_deg=40.0, mount_height_m=0.5)
    scan = world.hazard_sensor(cfg).scan()
    assert scan.is_ground.sum() > 0
    assert len(scan.obstacle_points(0.05)) == 0
    # Rays pointing back over the rover's own body still report ground, never the rover.
    assert not np.isin(scan.geom_id, world.rover.geom_ids).any()
    assert not np.isin(world.hazard_sensor(cfg).scan(ground="mujoco").geom_id,
                       world.rover.geom_ids).any()


def test_a_hill_hides_the_rock():
    x = _grid_x()
    ridge = 1.5 * np.exp(-((x - 3.0) ** 2) / (2 * 0.7**2))  # N-S ridge at x = 3 m, 1.5 m high
    assert _rock_seen(_world(np.zeros((N, N)), ONE_ROCK), WIDE)   # control: visible
    world = _world(ridge, ONE_ROCK)
    scan = world.hazard_sensor(WIDE).scan()
    assert not scan.is_rock.any()
    assert scan.is_ground.any()  # the rays hit the hill instead
    assert np.nanmax(scan.points_m[scan.hit, 0]) < 4.5


def test_nothing_beyond_range():
    far = Rocks(x_m=[12.0], y_m=[0.0], diameter_m=[0.8], height_m=[0.5])
    world = _world(np.zeros((N, N)), far)
    shallow = dict(fov_deg=30, n_rays=15, n_rows=6, vfov_deg=6, pitch_deg=3.0,
                   mount_height_m=0.8)
    assert _rock_seen(world, HazardSensorConfig(range_m=15.0, **shallow))  # control
    near = world.hazard_sensor(HazardSensorConfig(range_m=8.0, **shallow)).scan()
    assert not near.is_rock.any()
    assert np.all(near.dist_m[near.hit] <= 8.0)


def test_terrain_line_of_sight_agrees_with_mujoco_rays():
    rng = np.random.default_rng(11)
    elev = gaussian_filter(rng.normal(0, 6.0, (N, N)), 4.0)  # smooth hills, ~0.5 m relief
    world = _world(elev, None)
    cfg = HazardSensorConfig(fov_deg=120, range_m=10.0, n_rays=25, n_rows=5, vfov_deg=30,
                             pitch_deg=30.0, mount_height_m=0.8)
    sensor = world.hazard_sensor(cfg)
    grid, mj = sensor.scan(), sensor.scan(ground="mujoco")
    assert grid.hit.sum() > 100
    np.testing.assert_array_equal(grid.hit, mj.hit)
    # Bilinear march vs MuJoCo's triangulated hfield: same surface to within centimetres.
    np.testing.assert_allclose(grid.dist_m[grid.hit], mj.dist_m[mj.hit], atol=0.03)


def test_sensor_follows_the_rover_heading():
    rocks = Rocks(x_m=[0.0], y_m=[5.0], diameter_m=[0.8], height_m=[0.5])  # north of start
    world = _world(np.zeros((N, N)), rocks)
    assert not _rock_seen(world, WIDE)                 # facing east: not in view
    world.place_rover(0.0, 0.0, math.pi / 2, settle_s=0.3)
    assert _rock_seen(world, WIDE)                     # facing north: seen


def test_config_validation():
    with pytest.raises(InputError, match=r"hazard sensor"):
        HazardSensorConfig(range_m=0.0)
    world = _world(np.zeros((9, 9)), None)
    with pytest.raises(InputError, match=r"ground: expected 'grid' or"):
        world.hazard_sensor().scan(ground="lidar")
    # Directions are unit vectors with the configured pitch at the centre row.
    d = HazardSensorConfig(n_rays=3, n_rows=1, pitch_deg=20.0).body_directions()
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    assert math.degrees(math.asin(-d[1, 2])) == pytest.approx(20.0)
    assert mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_SITE, "hazard_mount") >= 0


def test_pan_sees_a_rock_behind():
    """The deployment panorama: a rock behind the rover is out of the forward fan, and in
    view once the pattern is panned half a turn."""
    world = _world(np.zeros((N, N)), Rocks(x_m=[-5.0], y_m=[0.0], diameter_m=[0.8],
                                             height_m=[0.5]))
    sensor = world.hazard_sensor(WIDE)
    assert not sensor.scan().is_rock.any()
    back = sensor.scan(pan_rad=math.pi)
    assert back.is_rock.any()
    pts = back.obstacle_points(0.1)
    assert np.all(np.hypot(pts[:, 0] + 5.0, pts[:, 1]) <= 0.4 + 1e-6)
