"""World assembly: heightfield placement in the site frame, rock placement, model constants,
named accessors, corridor filter."""

from __future__ import annotations

import itertools
import math

import mujoco
import numpy as np
import pytest

from planner.core.errors import InputError
from planner.core.frames import GridFrame
from sim.arena import (
    GROUP_ROCKS,
    GROUP_TERRAIN,
    Arena,
    HeightfieldView,
    Rocks,
    TerrainPatch,
    corridor_mask,
)
from sim.rover import WHEELS
from sim.world import RockTiles, World


def _ray_down(world: World, x: float, y: float, group: int) -> tuple[float, int]:
    """Height of the first surface of ``group`` under site (x, y), by a MuJoCo ray cast."""
    mask = np.zeros(6, dtype=np.uint8)
    mask[group] = 1
    gid = np.array([-1], dtype=np.int32)
    top = 1000.0
    d = mujoco.mj_ray(world.model, world.data, np.array([x, y, top]), np.array([0, 0, -1.0]),
                      mask, 1, -1, gid)
    return (top - d if d >= 0 else math.nan), int(gid[0])


def test_hfield_bump_is_at_its_site_coordinates():
    # Asymmetric window (rows != cols), off-origin centre, 0.5 m cells: a row flip, a
    # transposition, a half-cell offset or a wrong span would all move the bump.
    rows, cols, mpp = 41, 61, 0.5
    centre = (120.0, -35.5)
    elev = np.full((rows, cols), 3.0, dtype=np.float32)
    bump_col, bump_row = 45, 9          # north-east quadrant
    elev[bump_row, bump_col] = 5.5
    elev[30, 5] = 2.0                   # a pit in the south-west, to fix the scale's base
    patch = TerrainPatch(elev, mpp, centre)
    world = World(Arena(patch))
    bx, by = GridFrame((rows, cols), mpp).px_to_m(np.array([bump_col, bump_row])) + centre
    z, gid = _ray_down(world, bx, by, GROUP_TERRAIN)
    assert gid == world.model.geom("terrain").id
    assert z == pytest.approx(5.5, abs=1e-4)
    # One cell away in each direction the ground is back at 3 m.
    for dx, dy in ((mpp, 0), (-mpp, 0), (0, mpp), (0, -mpp)):
        assert _ray_down(world, bx + dx, by + dy, GROUP_TERRAIN)[0] == pytest.approx(3.0, abs=1e-4)
    # Halfway to a neighbour the surface is halfway up (linear along the cell edge).
    assert _ray_down(world, bx + mpp / 2, by, GROUP_TERRAIN)[0] == pytest.approx(4.25, abs=1e-3)
    px, py = GridFrame((rows, cols), mpp).px_to_m(np.array([5, 30])) + centre
    assert _ray_down(world, px, py, GROUP_TERRAIN)[0] == pytest.approx(2.0, abs=1e-4)
    # The patch's frame is the window's GridFrame: its cells sit at their site metres.
    assert patch.frame == GridFrame((rows, cols), mpp, centre)
    assert np.allclose(patch.frame.rc_to_xy(np.array([bump_row, bump_col])), (bx, by))
    # The helper agrees at cell centres and along edges.
    assert patch.terrain_height_m(bx, by) == pytest.approx(5.5)
    assert patch.terrain_height_m(bx + mpp / 2, by) == pytest.approx(4.25)
    # Outer extent: the corner vertices are at the window's outer cell centres.
    xmin, xmax, ymin, ymax = patch.bounds_m
    assert xmax - xmin == pytest.approx((cols - 1) * mpp)
    assert (xmin + xmax) / 2 == pytest.approx(centre[0])
    assert (ymin + ymax) / 2 == pytest.approx(centre[1])


def test_heightfield_view_reads_back_the_patch():
    rng = np.random.default_rng(3)
    elev = rng.normal(0.0, 2.0, (33, 47)).astype(np.float32)
    patch = TerrainPatch(elev, 1.5, (-10.0, 7.0))
    world = World(Arena(patch))
    view = HeightfieldView(world.model)
    x = rng.uniform(patch.bounds_m[0], patch.bounds_m[1], 200)
    y = rng.uniform(patch.bounds_m[2], patch.bounds_m[3], 200)
    np.testing.assert_allclose(view.height_m(x, y), patch.terrain_height_m(x, y), atol=1e-4)
    assert view.mpp == pytest.approx(1.5)
    assert view.frame.shape == patch.frame.shape
    assert np.allclose(view.frame.center_xy_m, patch.frame.center_xy_m)
    assert np.allclose(view.frame.bounds_m, patch.bounds_m)


def test_terrain_height_bilinear_on_a_plane_is_exact():
    frame = GridFrame((21, 31), 2.0)
    cols, rows = np.meshgrid(np.arange(31), np.arange(21))
    xy = frame.px_to_m(np.stack([cols, rows], axis=-1))
    elev = (0.1 * xy[..., 0] - 0.05 * xy[..., 1] + 4.0).astype(np.float32)
    patch = TerrainPatch(elev, 2.0, (0.0, 0.0))
    x = np.array([-13.3, 0.7, 22.1])
    y = np.array([5.5, -1.2, 9.9])
    np.testing.assert_allclose(patch.terrain_height_m(x, y), 0.1 * x - 0.05 * y + 4.0, atol=1e-5)


def test_rocks_are_half_buried_with_visible_height_and_named():
    n = 33
    x = np.arange(n) - (n - 1) / 2
    elev = np.tile(0.2 * x, (n, 1)).astype(np.float32)  # ~11 deg slope up to the east
    patch = TerrainPatch(elev, 1.0)
    rocks = Rocks(x_m=[3.0, -5.0, 8.0], y_m=[2.0, -4.0, 9.0], diameter_m=[0.8, 1.2, 0.5],
                  height_m=[0.4, 0.5, 0.25])
    world = World(Arena(patch, rocks))
    for i in range(3):
        g = world.model.geom(f"rock_{i}")
        assert int(g.group[0]) == GROUP_ROCKS
        ground = patch.terrain_height_m(rocks.x_m[i], rocks.y_m[i])
        top, gid = _ray_down(world, rocks.x_m[i], rocks.y_m[i], GROUP_ROCKS)
        assert gid == g.id
        assert top - ground == pytest.approx(rocks.height_m[i], abs=1e-6)
        assert g.size[0] == pytest.approx(rocks.diameter_m[i] / 2)
    assert world.rover.is_rock_geom.sum() == 3
    assert world.arena.rock_names == ["rock_0", "rock_1", "rock_2"]


def test_world_constants_and_named_accessors():
    world = World(Arena(TerrainPatch(np.zeros((9, 9), np.float32), 1.0)))
    m = world.model
    assert m.opt.timestep == pytest.approx(0.005)
    np.testing.assert_allclose(m.opt.gravity, [0, 0, -1.62])
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    rv = world.rover
    assert m.body_subtreemass[rv.body_id] == pytest.approx(40.0)
    assert rv.wheel_radius_m == pytest.approx(0.15)
    assert 0.15 <= rv.clearance_m <= 0.2
    # Footprint over the wheels: about 1.0 m long, 0.9-1.0 m wide.
    wheel_w = 2 * float(m.geom("wheel_fl").size[1])
    assert rv.wheelbase_m + 2 * rv.wheel_radius_m == pytest.approx(1.0, abs=0.02)
    assert 0.9 <= rv.track_m + wheel_w <= 1.0
    for w in WHEELS:
        assert m.actuator(f"wheel_{w}").id >= 0
        assert m.sensor(f"enc_{w}_pos").id >= 0
    # Chassis inertia is a real box's, not a point or a default.
    box = m.body_inertia[rv.body_id]
    assert box[2] > box[0] > 0
    assert world.data.actuator("wheel_fl").ctrl.shape == (1,)
    assert world.data.sensor("imu_quat").data.shape == (4,)


def test_place_rover_aligns_to_slope_and_rejects_outside():
    n = 33
    x = np.arange(n) - (n - 1) / 2
    elev = np.tile(np.tan(np.radians(15.0)) * x, (n, 1)).astype(np.float32)
    world = World(Arena(TerrainPatch(elev, 1.0)))
    world.place_rover(1.0, -2.0, yaw_rad=0.3)
    pose = world.rover.pose
    assert (pose.x, pose.y) == pytest.approx((1.0, -2.0), abs=0.05)
    assert pose.yaw == pytest.approx(0.3, abs=1e-6)
    assert math.degrees(world.rover.tilt_rad) == pytest.approx(15.0, abs=0.5)
    with pytest.raises(InputError, match=r"rover start"):
        world.place_rover(100.0, 0.0)


def test_corridor_mask_matches_brute_force():
    rng = np.random.default_rng(7)
    x = rng.uniform(-50, 50, 1000)
    y = rng.uniform(-50, 50, 1000)
    line = np.array([[-40.0, -40.0], [0.0, 10.0], [30.0, 10.0], [45.0, 45.0]])
    got = corridor_mask(x, y, line, width_m=8.0)
    # Brute force: sample the polyline densely.
    t = np.linspace(0, 1, 1500)[:, None]
    dense = np.concatenate([a + t * (b - a) for a, b in itertools.pairwise(line)])
    dmin = np.sqrt(((np.stack([x, y], 1)[:, None, :] - dense[None]) ** 2).sum(-1)).min(1)
    sure = np.abs(dmin - 4.0) > 0.05  # away from the boundary, where sampling is exact enough
    np.testing.assert_array_equal(got[sure], (dmin <= 4.0)[sure])
    assert 0 < got.sum() < len(x)
    # A margin (e.g. rock radius) widens it.
    assert corridor_mask(x, y, line, 8.0, margin_m=2.0).sum() > got.sum()


def test_bad_inputs_raise_input_error():
    with pytest.raises(InputError, match=r"elevation"):
        TerrainPatch(np.zeros(5, np.float32), 1.0)
    with pytest.raises(InputError, match=r"mpp: expected a positive"):
        TerrainPatch(np.zeros((5, 5), np.float32), 0.0)
    bad = np.zeros((5, 5), np.float32)
    bad[2, 2] = np.nan
    with pytest.raises(InputError, match=r"elevation"):
        TerrainPatch(bad, 1.0)
    with pytest.raises(InputError, match=r"rocks: expected x_m, y_m,"):
        Rocks([0.0, 1.0], [0.0], [1.0], [0.5])
    with pytest.raises(InputError, match=r"rocks: expected finite positions"):
        Rocks([0.0], [0.0], [-1.0], [0.5])
    with pytest.raises(InputError, match=r"polyline"):
        corridor_mask(np.zeros(3), np.zeros(3), np.zeros((3, 3)), 1.0)


def _tiles_site():
    """Flat 81 x 41 m; rock 0 on the rover's line (y = -3 m) at x = 12 m, two others off it."""
    patch = TerrainPatch(np.zeros((41, 81), np.float32), 1.0)
    rocks = Rocks(x_m=[12.0, -35.0, 5.0], y_m=[-3.0, 15.0, 6.0], diameter_m=[0.8, 0.6, 0.5],
                  height_m=[0.4, 0.3, 0.25])
    return patch, rocks


def test_rock_tiles_hold_the_rocks_within_reach_under_their_global_names():
    patch, rocks = _tiles_site()
    tiles = RockTiles(patch, rocks, tile_m=20.0, reach_m=9.0, hysteresis_m=2.0)
    assert tiles.key_at(-0.1, -0.1) == (-1, -1) and tiles.key_at(12.0, 0.0) == (0, 0)
    # Tile (-1, -1) spans x -20..0, y -20..0: rock 0 is 12 m east of its edge (beyond
    # 9 + 2 m + its 0.4 m radius), rock 2 is 5 m east and 6 m north (7.8 m to the corner).
    assert tiles.rock_ids((-1, -1)).tolist() == [2]
    assert tiles.rock_ids((0, -1)).tolist() == [0, 2]
    w = tiles.world((0, -1))
    assert w.arena.rock_names == ["rock_0", "rock_2"]
    g2r = tiles.geom_to_rock((0, -1))
    assert g2r[w.model.geom("rock_2").id] == 2 and g2r[w.model.geom("terrain").id] == -1
    assert tiles.world((0, -1)) is w and tiles.built == 1 and tiles.most_rocks == 2
    assert not tiles.needs_switch((-1, -1), 1.5, -1.0) and tiles.needs_switch((-1, -1), 2.5, -1.0)
    # Only the `keep` most recently used worlds stay compiled.
    small = RockTiles(patch, rocks, tile_m=20.0, reach_m=9.0, keep=2)
    a, b = small.world((0, 0)), small.world((1, 0))
    assert small.world((0, 0)) is a  # (0, 0) is now the most recent: (1, 0) goes next
    small.world((2, 0))
    assert small.world((0, 0)) is a and small.built == 3
    assert small.world((1, 0)) is not b and small.built == 4
    with pytest.raises(InputError, match=r"rock tiles"):
        RockTiles(patch, rocks, tile_m=0.0, reach_m=9.0)


def _drive_east(step_world, n_blocks: int) -> tuple[np.ndarray, list[int]]:
    """Drive east at 0.5 m/s in blocks of 10 steps; ``step_world()`` returns the world to
    step next. Returns the final qpos and the rock indices touched (first contact)."""
    touched: list[int] = []
    w = step_world()
    for _ in range(n_blocks):
        w = step_world()
        w.step(10)
        if not touched and w.rover.touching_rock():
            touched = w.rover.rock_contact_indices()
    return w.data.qpos.copy(), touched


def test_switching_tile_worlds_matches_one_world_with_every_rock():
    """The rover drives from tile (-1, -1) into tile (0, -1) and into rock 0. Moving the state
    between the tile worlds must reproduce the drive in one world holding every rock: the
    same track and the same contact (rock 0 exists only in the second tile's world)."""
    patch, rocks = _tiles_site()
    one = World(Arena(patch, rocks))
    one.place_rover(-6.0, -3.0, 0.0, settle_s=0.2)
    one.rover.drive(0.5, 0.0)
    ref_q, ref_hit = _drive_east(lambda: one, 3400)  # 17 s: 8.5 m, into the rock at x 12
    assert ref_hit == [0]

    tiles = RockTiles(patch, rocks, tile_m=20.0, reach_m=9.0, hysteresis_m=2.0)
    state = {"key": tiles.key_at(-6.0, -3.0), "switches": 0}
    first = tiles.world(state["key"])
    first.place_rover(-6.0, -3.0, 0.0, settle_s=0.2)
    first.rover.drive(0.5, 0.0)

    def current() -> World:
        w = tiles.world(state["key"])
        x, y = w.rover.pose.x, w.rover.pose.y
        if tiles.needs_switch(state["key"], x, y):
            state["key"] = tiles.key_at(x, y)
            new = tiles.world(state["key"])
            new.copy_state(w)
            state["switches"] += 1
            return new
        return w

    q, hit = _drive_east(current, 3400)
    assert state["switches"] == 1 and state["key"] == (0, -1)
    assert hit == [0]
    # Equal to the last bit here (MuJoCo 4.0.1); leaving out the solver's warm start in
    # copy_state already shows as ~3e-10 m, the actuator activations as centimetres.
    np.testing.assert_allclose(q, ref_q, rtol=0, atol=1e-12)


def test_copy_state_rejects_another_rover():
    patch, _ = _tiles_site()
    w = World(Arena(patch))
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body()
    body.add_freejoint()
    body.add_geom(size=[0.1, 0.1, 0.1])  # a free box: no wheels, no actuators
    bogus = World.__new__(World)  # only model and data are read
    bogus.model = spec.compile()
    bogus.data = mujoco.MjData(bogus.model)
    with pytest.raises(InputError, match=r"world state"):
        w.copy_state(bogus)
