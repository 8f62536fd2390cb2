"""Hazard cameras: a body-fixed stereo pair at the front of the chassis (and one at the rear),
read as the 3-D points their stereo range image gives, cast against the simulated world.

The pair is MER's Hazcams (Maki et al. 2003, "Mars Exploration Rover engineering cameras",
JGR 108(E12) 8071): a 124 deg square field of view (an f-theta fisheye), 2.1 mrad a pixel, a
10 cm stereo baseline, the front pair about 0.5 m above the ground with its boresight 45 deg
below the horizon, and stereo coverage of about 3 x 4 m of terrain in front of the rover
(their rear pair looks back the same way). The mount (position and boresight) is the site
``hazcam_front`` / ``hazcam_rear`` of ``models/rover.xml``: 0.52 m above flat ground at the
chassis front edge, pitched 45 deg down. What the config adds:

- ``range_m`` 5 m: a 10 cm baseline at 2.1 mrad/px and a quarter-pixel disparity error ranges
  to ``0.0053 z^2`` m, 13 cm at 5 m: beyond that a 0.18 m rock (the rover's clearance) is not
  told from the ground; GESTALT maps likewise stop a few metres out;
- ``min_range_m`` 0.3 m: nearer, the two views do not overlap enough to match;
- ``lowest_deg`` -80: rays steeper than this look back under the camera, at the rover's own
  deck and front wheels;
- the near-field blind zone follows: the ground beside and under the chassis is outside the
  view (``view_class`` calls what lies within ``near_field_m`` of a camera and out of its
  view the blind zone), so what the rover drives over was mapped from further back, by
  earlier scans.

A stereo range image has a point per pixel; the sensor keeps a subsample of it, about every
``ground_step_m`` on flat ground both along and across the view (rows at equal ground distance,
more rays across the far rows), plus a few rows above the furthest ground row for tall faces.

How it reads the world (the rays never read any truth list, only the compiled model):
- Rocks: the rock geoms (group 3, half-buried ellipsoids) of the compiled model, intersected
  in closed form in one compiled pass over the rocks within reach (numba). ``mj_multiRay``
  does the same per geom but cost 1.4 us a ray with 80 rock geoms (1.3 ms a scan of 900 rays
  on this machine), more than the rest of a scan together; ``scan(ground="mujoco")`` casts
  with MuJoCo instead, and the tests check the two agree.
- Terrain: line of sight over the compiled model's own heightfield data (``HeightfieldView``),
  exact for its bilinear surface: each ray visits the cells it crosses and solves a quadratic
  in each (numba). MuJoCo ray casts against a large heightfield are very slow for
  near-horizontal rays.
- Each ray reports the nearer hit. A hill or a rock in front of another rock hides it
  (occlusion); a hit nearer than ``min_range_m`` or beyond ``range_m`` gives no point.

Units: m, rad (``_deg`` where named); points in the site frame (= MuJoCo world frame).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from planner.core.errors import InputError
from sim.arena import GROUP_ROCKS, GROUP_TERRAIN, HeightfieldView
from sim.rover import Rover
from sim.sensor_rays import _cast_ellipsoids, _march, _resolve

CAMERA_SITES = {"front": "hazcam_front", "rear": "hazcam_rear"}
VIEW_IN, VIEW_BLIND, VIEW_OUT = 0, 1, 2  # HazardSensorConfig.view_class
# Rows of rays above the furthest ground row (deg above it): faces of rocks at the far edge of
# the range stand up into them.
HIGH_ROWS_DEG = (0.75, 1.5, 2.5, 4.0)


def _fisheye_uv(dirs_cam: np.ndarray) -> np.ndarray:
    """f-theta image angles ``(u, v)`` (rad) of camera-frame directions (x boresight, y left,
    z up): the angle off the boresight split along the image axes."""
    x, y, z = dirs_cam[..., 0], dirs_cam[..., 1], dirs_cam[..., 2]
    theta = np.arccos(np.clip(x / np.linalg.norm(dirs_cam, axis=-1), -1.0, 1.0))
    phi = np.arctan2(z, y)
    return np.stack([theta * np.cos(phi), theta * np.sin(phi)], axis=-1)


@dataclass(frozen=True)
class HazardSensorConfig:
    """Optics of each hazcam pair and the subsample of its range image (see the module doc).
    Angles deg, distances m."""

    fov_deg: float = 124.0
    range_m: float = 5.0
    min_range_m: float = 0.3
    lowest_deg: float = -80.0
    ground_step_m: float = 0.15
    near_field_m: float = 1.5  # the blind zone's reach from the camera (view_class)

    def __post_init__(self) -> None:
        if not (0 < self.fov_deg < 180 and 0 <= self.min_range_m < self.range_m
                and -90 < self.lowest_deg < 0 and 0 < self.ground_step_m <= 1.0
                and self.near_field_m >= 0):
            raise InputError("hazard sensor: expected 0 < fov_deg < 180, 0 <= min_range_m < "
                             "range_m, -90 < lowest_deg < 0, 0 < ground_step_m <= 1, "
                             f"near_field_m >= 0; got {self}")

    def camera_directions(self, height_m: float, pitch_rad: float) -> np.ndarray:
        """Unit ray directions ``(N, 3)`` in a level frame at the camera (x the boresight's
        heading, y left, z up) for a camera ``height_m`` over flat ground pitched
        ``pitch_rad`` down: rows at ground distances ``ground_step_m`` apart from the lowest
        ray out to the range, a few rows above, each row's azimuths ``ground_step_m`` apart
        at its range; only those inside the square fisheye field of view."""
        h = float(height_m)
        lo = math.radians(self.lowest_deg)
        d_near = h / math.tan(-lo)
        d_far = math.sqrt(max(self.range_m ** 2 - h * h, 0.0))
        ground = np.arange(d_near, d_far + 1e-9, self.ground_step_m)
        el = [-math.atan2(h, d) for d in ground]
        slant = [math.hypot(h, d) for d in ground]
        top = el[-1] if el else lo
        for extra in HIGH_ROWS_DEG:
            el.append(top + math.radians(extra))
            slant.append(self.range_m)
        half = math.radians(self.fov_deg) / 2.0
        c, s = math.cos(pitch_rad), math.sin(pitch_rad)
        out = []
        for e, rng in zip(el, slant, strict=True):
            n = max(math.ceil(2.0 * math.pi * rng / self.ground_step_m), 8)
            az = np.linspace(-math.pi, math.pi, n, endpoint=False)
            d = np.stack([np.cos(e) * np.cos(az), np.cos(e) * np.sin(az),
                          np.full(n, math.sin(e))], axis=1)
            # Level frame -> camera frame (pitched down about y: boresight (c, 0, -s)).
            cam = np.stack([c * d[:, 0] - s * d[:, 2], d[:, 1], s * d[:, 0] + c * d[:, 2]],
                           axis=1)
            uv = _fisheye_uv(cam)
            keep = (np.abs(uv[:, 0]) <= half) & (np.abs(uv[:, 1]) <= half)
            out.append(d[keep])
        return np.concatenate(out) if out else np.zeros((0, 3))

    def view_class(self, cam_xyz_m: np.ndarray, cam_rot: np.ndarray, points_m: np.ndarray,
                   ) -> np.ndarray:
        """Where points ``(K, 3)`` (site m) stand for a camera at ``cam_xyz_m`` with rotation
        ``cam_rot`` (camera frame to world, x the boresight): ``VIEW_IN`` inside the field of
        view, between the minimum range and the range, and not below the lowest ray;
        ``VIEW_BLIND`` not in view but within ``near_field_m`` of the camera (beside and under
        the chassis, under its nose: the near-field blind zone, which earlier scans covered
        when it lay ahead); ``VIEW_OUT`` anywhere else."""
        rel = np.atleast_2d(np.asarray(points_m, dtype=np.float64)) - cam_xyz_m
        dist = np.linalg.norm(rel, axis=1)
        uv = _fisheye_uv(rel @ np.asarray(cam_rot))
        half = math.radians(self.fov_deg) / 2.0
        el = np.arcsin(np.clip(rel[:, 2] / np.maximum(dist, 1e-12), -1.0, 1.0))
        inside = ((np.abs(uv[:, 0]) <= half) & (np.abs(uv[:, 1]) <= half)
                  & (el >= math.radians(self.lowest_deg)) & (dist >= self.min_range_m)
                  & (dist <= self.range_m))
        blind = ~inside & (np.hypot(rel[:, 0], rel[:, 1]) <= self.near_field_m)
        return np.where(inside, VIEW_IN, np.where(blind, VIEW_BLIND, VIEW_OUT)).astype(np.int8)

    def in_view(self, cam_xyz_m: np.ndarray, cam_rot: np.ndarray, points_m: np.ndarray,
                ) -> np.ndarray:
        """True for the points ``(K, 3)`` (site m) inside the field of view and range of a
        camera at ``cam_xyz_m`` with rotation ``cam_rot`` (see ``view_class``)."""
        return self.view_class(cam_xyz_m, cam_rot, points_m) == VIEW_IN


@dataclass(frozen=True)
class HazardScan:
    """One scan of one camera pair. Per ray: ``dist_m`` (inf if no point), ``points_m`` (NaN
    if none), ``geom_id`` (-1 if none), ``is_rock``, ``is_ground``, ``too_near`` (blocked
    nearer than the minimum range: no point). ``height_above_ground_m`` is the point's z less
    the ground height under it (NaN if none). ``camera``: ``"front"`` or ``"rear"``;
    ``cam_rot``: camera frame to world at the scan."""

    camera: str
    origin_m: np.ndarray
    cam_rot: np.ndarray
    directions: np.ndarray
    dist_m: np.ndarray
    points_m: np.ndarray
    geom_id: np.ndarray
    is_rock: np.ndarray
    is_ground: np.ndarray
    too_near: np.ndarray
    height_above_ground_m: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        return np.isfinite(self.dist_m)

    def obstacle_points(self, threshold_m: float = 0.1) -> np.ndarray:
        """``(K, 3)`` site-frame points more than ``threshold_m`` above the ground."""
        keep = self.hit & (self.height_above_ground_m > threshold_m)
        return self.points_m[keep]


class HazardSensor:
    """The rover's hazcam pairs in a compiled world (see the module doc)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, rover: Rover,
                 config: HazardSensorConfig | None = None,
                 hfield: HeightfieldView | None = None) -> None:
        self.model = model
        self.data = data
        self.rover = rover
        self.config = cfg = config or HazardSensorConfig()
        self.hfield = hfield or HeightfieldView(model)
        # Per camera: mount (body frame), camera-to-body rotation, level-frame ray pattern.
        self._cams: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        for name, site_name in CAMERA_SITES.items():
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site_name) < 0:
                raise InputError(f"model: expected a camera site {site_name!r} on the chassis")
            site = model.site(site_name)
            if int(site.bodyid[0]) != rover.body_id:
                raise InputError(f"model: expected site {site_name!r} on the chassis body")
            rot = np.empty(9)
            mujoco.mju_quat2Mat(rot, np.asarray(site.quat, dtype=np.float64))
            rot = rot.reshape(3, 3)
            bore = rot[:, 0]
            pitch = math.atan2(-bore[2], math.hypot(bore[0], bore[1]))
            yaw = math.atan2(bore[1], bore[0])
            height = float(site.pos[2]) + rover.axle_height_m
            level = cfg.camera_directions(height, pitch)
            cy, sy = math.cos(yaw), math.sin(yaw)
            body_dirs = level @ np.array([[cy, sy, 0.0], [-sy, cy, 0.0], [0.0, 0.0, 1.0]])
            self._cams[name] = (np.array(site.pos, dtype=np.float64), rot,
                                np.ascontiguousarray(body_dirs))
        n = {len(v[2]) for v in self._cams.values()}
        if len(n) != 1:
            raise InputError("model: the front and rear hazcams must see alike (same mount "
                             "height and pitch)")
        self.n_rays = n.pop()
        hf = self.hfield
        self._elev = np.ascontiguousarray(hf.elevation_m, dtype=np.float64)
        h, w = self._elev.shape
        self._x0 = hf.center_xy_m[0] - (w - 1) / 2 * hf.mpp   # site x of column 0
        self._y0 = hf.center_xy_m[1] + (h - 1) / 2 * hf.mpp   # site y of row 0 (north)
        # Rock geoms of the compiled world (static: their pose after mj_forward is final).
        rock = np.flatnonzero(rover.is_rock_geom)
        mujoco.mj_kinematics(model, data)
        self._rock_gid = rock.astype(np.int32)
        self._rock_c = np.ascontiguousarray(data.geom_xpos[rock], dtype=np.float64)
        self._rock_r = np.ascontiguousarray(data.geom_xmat[rock], dtype=np.float64)
        self._rock_s = np.ascontiguousarray(model.geom_size[rock], dtype=np.float64)
        bad = model.geom_type[rock] != mujoco.mjtGeom.mjGEOM_ELLIPSOID
        if bad.any():
            raise InputError("model: expected every rock geom to be an ellipsoid")
        self._rock_reach = self._rock_s.max(axis=1) if len(rock) else np.zeros(0)
        self._dist = np.empty(self.n_rays)
        self._which = np.empty(self.n_rays, dtype=np.int64)
        self._rock_group = np.zeros(6, dtype=np.uint8)
        self._rock_group[GROUP_ROCKS] = 1
        self._all_group = self._rock_group.copy()
        self._all_group[GROUP_TERRAIN] = 1

    @property
    def cameras(self) -> tuple[str, ...]:
        return tuple(self._cams)

    def pose(self, camera: str = "front") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Camera origin (site m), camera-to-world rotation and world ray directions
        ``(N, 3)`` now."""
        if camera not in self._cams:
            raise InputError(f"camera: expected one of {', '.join(self._cams)}, got {camera!r}")
        pos, rot, dirs = self._cams[camera]
        body = self.rover.body_id
        r = self.data.xmat[body].reshape(3, 3)
        origin = self.data.xpos[body] + r @ pos
        return origin, r @ rot, np.ascontiguousarray(dirs @ r.T)

    def _march_ground(self, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        return _march(np.ascontiguousarray(origin, dtype=np.float64), dirs, self._elev,
                      self._x0, self._y0, self.hfield.mpp, float(self.config.range_m))

    def scan(self, camera: str = "front", ground: str = "grid") -> HazardScan:
        """Range image of one camera pair from the current state (after ``mj_step`` or
        ``forward``). ``ground``: ``"grid"`` (default: the compiled rock cast and the
        heightfield march) or ``"mujoco"`` (``mj_multiRay`` against rocks and heightfield;
        slow for flat rays, for the tests)."""
        if ground not in ("grid", "mujoco"):
            raise InputError(f"ground: expected 'grid' or 'mujoco', got {ground!r}")
        origin, cam_rot, dirs = self.pose(camera)
        cfg = self.config
        n = len(dirs)
        if ground == "grid":
            near = np.flatnonzero(np.hypot(*(self._rock_c[:, :2] - origin[:2]).T)
                                  <= cfg.range_m + self._rock_reach) if len(self._rock_gid) \
                else np.zeros(0, np.int64)
            _cast_ellipsoids(origin, dirs, self._rock_c, self._rock_r, self._rock_s, near,
                             float(cfg.range_m), self._dist, self._which)
            d_rock = self._dist.copy()
            g_rock = (np.where(self._which >= 0, self._rock_gid[np.maximum(self._which, 0)], -1)
                      if len(self._rock_gid) else np.full(n, -1))
            d_ground = self._march_ground(origin, dirs)
        else:
            gid = np.zeros(n, dtype=np.int32)
            dist = np.zeros(n)
            mujoco.mj_multiRay(self.model, self.data, origin, dirs.ravel(), self._all_group, 1,
                               self.rover.body_id, gid, dist, None, n, cfg.range_m)
            hitm = (gid >= 0) & (dist <= cfg.range_m)
            is_terrain = gid == self.hfield.geom_id
            d_rock = np.where(hitm & ~is_terrain, dist, np.inf)
            g_rock = np.where(hitm & ~is_terrain, gid, -1)
            d_ground = np.where(hitm & is_terrain, dist, np.inf)
        dist, gid, pts, above, too_near = _resolve(
            origin, dirs, d_rock, g_rock.astype(np.int32), d_ground, self.hfield.geom_id,
            float(cfg.min_range_m), self._elev, self._x0, self._y0, self.hfield.mpp)
        is_rock = np.zeros(n, dtype=bool)
        ok = gid >= 0
        is_rock[ok] = self.rover.is_rock_geom[gid[ok]]
        return HazardScan(camera=camera, origin_m=origin, cam_rot=cam_rot, directions=dirs,
                          dist_m=dist, points_m=pts, geom_id=gid, is_rock=is_rock,
                          is_ground=gid == self.hfield.geom_id, too_near=too_near,
                          height_above_ground_m=above)

    def obstacle_points(self, threshold_m: float = 0.1) -> np.ndarray:
        """Scan the front pair now and return ``(K, 3)`` site-frame points more than
        ``threshold_m`` above the ground."""
        return self.scan().obstacle_points(threshold_m)
