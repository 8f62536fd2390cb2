"""Hazcam pairs: mounted as MER's (0.52 m, 45 deg down), they see rocks in their 124 deg field
of view and range and nothing beside, behind, beyond range or in the near field under the
nose; a hill or a nearer rock hides a rock; the compiled rock cast and the terrain line of
sight agree with MuJoCo's own ray casts; the rear pair sees behind; the rover never sees
itself; the view classes agree with where the rays go."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from planner.core.errors import InputError
from sim.arena import Arena, Rocks, TerrainPatch
from sim.sensors import VIEW_BLIND, VIEW_IN, VIEW_OUT, HazardSensorConfig
from sim.world import World

N = 65


def _grid_x() -> np.ndarray:
    return np.tile(np.arange(N) - (N - 1) / 2, (N, 1))


def _world(elev: np.ndarray, rocks: Rocks | None, yaw: float = 0.0) -> World:
    world = World(Arena(TerrainPatch(elev.astype(np.float32), 1.0), rocks))
    world.place_rover(0.0, 0.0, yaw, settle_s=0.3)
    return world


def _rock_hits(world: World, camera: str = "front", cfg: HazardSensorConfig | None = None,
               threshold_m: float = 0.1) -> int:
    scan = world.hazard_sensor(cfg).scan(camera)
    return int(np.sum(scan.is_rock & (scan.height_above_ground_m > threshold_m)))


def _one_rock(x: float, y: float, d: float = 0.6) -> Rocks:
    return Rocks(x_m=[x], y_m=[y], diameter_m=[d], height_m=[0.5 * d])


def test_mount_and_ray_pattern():
    """The front pair sits 0.52 m over flat ground at the chassis front, looking 45 deg down;
    its points on flat ground fall from under the nose out to the range, about every 0.15 m
    along and across."""
    world = _world(np.zeros((N, N)), None)
    sensor = world.hazard_sensor()
    scan = sensor.scan()
    assert scan.origin_m[2] == pytest.approx(0.52, abs=0.01)
    assert scan.origin_m[0] == pytest.approx(0.42, abs=0.01)
    bore = scan.cam_rot[:, 0]
    assert math.degrees(math.asin(-bore[2])) == pytest.approx(45.0, abs=0.5)
    ground = scan.points_m[scan.hit]
    r = np.hypot(ground[:, 0] - scan.origin_m[0], ground[:, 1] - scan.origin_m[1])
    assert r.min() < 0.2 and 4.8 < r.max() <= 5.0
    assert len(scan.obstacle_points(0.05)) == 0
    # Spacing on the ground: the nearest neighbour of each point is about 0.15 m or less.
    from scipy.spatial import cKDTree
    d, _ = cKDTree(ground[:, :2]).query(ground[:, :2], k=2)
    assert np.median(d[:, 1]) <= 0.16
    # The widest rays are 62 deg off the boresight (half the 124 deg square view).
    cam = scan.directions @ scan.cam_rot
    theta = np.degrees(np.arccos(np.clip(cam[:, 0], -1, 1)))
    assert 55.0 < theta.max() <= 62.0 * math.sqrt(2) + 1e-6


def test_sees_a_rock_in_view_and_only_it():
    world = _world(np.zeros((N, N)), _one_rock(3.0, 1.0))
    scan = world.hazard_sensor().scan()
    rock_id = world.model.geom("rock_0").id
    assert set(scan.geom_id[scan.is_rock]) == {rock_id}
    pts = scan.obstacle_points(0.1)
    assert len(pts) > 5
    assert np.all(np.hypot(pts[:, 0] - 3.0, pts[:, 1] - 1.0) <= 0.3 + 1e-6)
    assert np.all(pts[:, 2] <= 0.3 + 1e-6)
    np.testing.assert_allclose(np.linalg.norm(scan.points_m[scan.hit] - scan.origin_m, axis=1),
                               scan.dist_m[scan.hit])


@pytest.mark.parametrize("where, seen", [((3.0, 0.0), True), ((2.0, 2.5), True),
                                         ((0.3, 2.5), False), ((-3.0, 0.0), False),
                                         ((6.5, 0.0), False)])
def test_field_of_view_and_range(where, seen):
    """Ahead and ahead-left within 5 m: seen. Beside the chassis (about 80 deg off the
    heading), behind, or 6 m out: not."""
    world = _world(np.zeros((N, N)), _one_rock(*where))
    assert (_rock_hits(world) > 0) == seen
    sensor = world.hazard_sensor()
    scan = sensor.scan()
    cls = sensor.config.view_class(scan.origin_m, scan.cam_rot,
                                   np.array([[where[0], where[1], 0.3]]))[0]
    assert (cls == VIEW_IN) == seen


def test_near_field_blind_zone_beside_the_chassis():
    """A small rock beside the chassis is out of the view (the blind zone); from 2 m
    further back an earlier scan had it in view."""
    world = _world(np.zeros((N, N)), Rocks([0.2], [0.85], [0.36], [0.18]))
    assert _rock_hits(world) == 0
    sensor = world.hazard_sensor()
    scan = sensor.scan()
    assert sensor.config.view_class(scan.origin_m, scan.cam_rot,
                                    np.array([[0.2, 0.85, 0.09]]))[0] == VIEW_BLIND
    world.place_rover(-2.0, 0.0, 0.0, settle_s=0.3)
    assert _rock_hits(world) > 0
    # Right under the nose is in view: the lowest ray (80 deg down) meets the ground 0.1 m
    # ahead of the camera.
    near = _world(np.zeros((N, N)), Rocks([0.62], [0.0], [0.36], [0.18]))
    assert _rock_hits(near) > 0


def test_rear_pair_sees_behind():
    world = _world(np.zeros((N, N)), _one_rock(-3.0, 0.5))
    assert _rock_hits(world, "front") == 0
    assert _rock_hits(world, "rear") > 0
    scan = world.hazard_sensor().scan("rear")
    assert scan.origin_m[0] == pytest.approx(-0.42, abs=0.01) and scan.camera == "rear"


def test_a_hill_hides_the_rock():
    x = _grid_x()
    ridge = 1.0 * np.exp(-((x - 2.0) ** 2) / (2 * 0.5**2))  # N-S ridge at x = 2 m, 1 m high
    assert _rock_hits(_world(np.zeros((N, N)), _one_rock(4.0, 0.0, 0.8))) > 0  # control
    world = _world(ridge, _one_rock(4.0, 0.0, 0.8))
    scan = world.hazard_sensor().scan()
    assert not scan.is_rock.any() and scan.is_ground.any()
    assert np.nanmax(scan.points_m[scan.hit, 0]) < 3.2


def test_a_nearer_rock_hides_a_smaller_one_behind():
    front, back = (2.0, 0.0, 1.2), (3.2, 0.0, 0.4)
    rocks = Rocks([front[0], back[0]], [front[1], back[1]], [front[2], back[2]],
                  [0.5 * front[2], 0.5 * back[2]])
    world = _world(np.zeros((N, N)), rocks)
    scan = world.hazard_sensor().scan()
    ids = set(scan.geom_id[scan.is_rock])
    assert world.model.geom("rock_0").id in ids and world.model.geom("rock_1").id not in ids
    alone = _world(np.zeros((N, N)), Rocks([back[0]], [back[1]], [back[2]], [0.5 * back[2]]))
    assert _rock_hits(alone) > 0


def test_rock_cast_agrees_with_mujoco_rays():
    rng = np.random.default_rng(4)
    n = 40
    x, y = rng.uniform(-1.0, 6.0, n), rng.uniform(-5.0, 5.0, n)
    keep = np.hypot(x, y) > 1.2
    d = rng.uniform(0.3, 1.0, keep.sum())
    world = _world(np.zeros((N, N)), Rocks(x[keep], y[keep], d, 0.5 * d))
    sensor = world.hazard_sensor()
    grid, mj = sensor.scan(), sensor.scan(ground="mujoco")
    assert grid.is_rock.sum() > 50
    np.testing.assert_array_equal(grid.is_rock, mj.is_rock)
    np.testing.assert_array_equal(grid.geom_id[grid.is_rock], mj.geom_id[mj.is_rock])
    np.testing.assert_allclose(grid.dist_m[grid.is_rock], mj.dist_m[mj.is_rock], atol=1e-6)


def test_terrain_line_of_sight_agrees_with_mujoco_rays():
    rng = np.random.default_rng(11)
    elev = gaussian_filter(rng.normal(0, 6.0, (N, N)), 4.0)  # smooth hills, ~0.5 m relief
    world = _world(elev, None)
    sensor = world.hazard_sensor()
    grid, mj = sensor.scan(), sensor.scan(ground="mujoco")
    assert grid.hit.sum() > 500
    both = grid.hit & mj.hit
    assert (grid.hit != mj.hit).sum() <= 0.01 * grid.hit.sum()  # grazing rays at the range
    # Bilinear surface vs MuJoCo's triangles: the same ground to within centimetres.
    assert np.quantile(np.abs(grid.dist_m[both] - mj.dist_m[both]), 0.99) < 0.03


def test_never_sees_the_rover_itself():
    world = _world(np.zeros((N, N)), None)
    for cam in ("front", "rear"):
        for ground in ("grid", "mujoco"):
            scan = world.hazard_sensor().scan(cam, ground=ground)
            assert not np.isin(scan.geom_id, world.rover.geom_ids).any()


def test_sensor_follows_the_rover_heading():
    world = _world(np.zeros((N, N)), _one_rock(0.0, 3.0))  # north of the start
    assert _rock_hits(world) == 0                      # facing east: not in view
    world.place_rover(0.0, 0.0, math.pi / 2, settle_s=0.3)
    assert _rock_hits(world) > 0                       # facing north: seen


def test_view_classes_match_the_rays():
    """Every point a ray returned is in view; a point right behind the rover is out of it."""
    world = _world(np.zeros((N, N)), _one_rock(2.5, -1.0))
    sensor = world.hazard_sensor()
    scan = sensor.scan()
    cls = sensor.config.view_class(scan.origin_m, scan.cam_rot, scan.points_m[scan.hit])
    assert np.all(cls == VIEW_IN)
    assert sensor.config.view_class(scan.origin_m, scan.cam_rot,
                                    np.array([[-2.0, 0.0, 0.0]]))[0] == VIEW_OUT


def test_config_validation():
    with pytest.raises(InputError, match=r"hazard sensor"):
        HazardSensorConfig(range_m=0.0)
    with pytest.raises(InputError):
        HazardSensorConfig(min_range_m=6.0)
    world = _world(np.zeros((9, 9)), None)
    with pytest.raises(InputError, match=r"ground: expected 'grid' or"):
        world.hazard_sensor().scan(ground="lidar")
    with pytest.raises(InputError):
        world.hazard_sensor().scan("left")
    assert mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_SITE, "hazcam_front") >= 0
    assert mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_SITE, "hazcam_rear") >= 0
