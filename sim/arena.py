"""The arena (dm_control sense): the truth terrain as a MuJoCo heightfield and the rocks as
static geoms, plus the physics options of the world (lunar gravity, 5 ms, implicitfast).

Frames. The MuJoCo world frame *is* the site frame of ``planner.core.frames``: metres ENU,
x east, y north, z up, origin at the centre of the full site grid. A ``TerrainPatch`` is a
crop of the site elevation: its own ``[row, col]`` array (row 0 north) on a ``GridFrame`` with
``mpp`` metres a cell and the site ``(x, y)`` of its centre (pixel ``((W-1)/2, (H-1)/2)``).
Each elevation sample becomes one heightfield vertex at exactly the site coordinates of its
cell centre.

MuJoCo heightfield conventions handled here: hfield row 0 lies at -y (south), so the array is
flipped; the data is normalised to [0, 1] and scaled by ``size[2]``, so the geom is lifted to the
patch minimum; ``size[0:2]`` are half extents between the *outer vertices*, so a patch of
``W`` columns spans ``(W-1) * mpp``. ``size[3]`` is the depth of the solid base below the
minimum.

Cell size: keep ``mpp`` no finer than about the wheel radius (0.15 m). At 0.05 m cells a rover
wheel overlaps so many hfield prisms that MuJoCo's 50-contacts-per-pair limit is hit, stepping
drops to ~6k steps/s and the rover stalls (NOTES). Finer input is accepted (the caller's choice)
but small rocks belong in ``add_rocks``, not in hfield detail.

Rocks are half-buried ellipsoids: centre at ground height, semi-axes ``(d/2, d/2, h)``, so the
visible height is ``h``. They are named ``rock_<i>`` (``i`` = index in the caller's arrays) and
live in geom group 3, so contacts can be attributed and ray casts restricted to them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.orbital.dem import MAX_ABS_HEIGHT_M

LUNAR_GRAVITY_M_S2 = 1.62
TIMESTEP_S = 0.005
# Regolith-on-wheel Coulomb friction (lunar soil internal friction angle ~35-40 deg).
REGOLITH_FRICTION = 0.85

TERRAIN_GEOM = "terrain"
TERRAIN_HFIELD = "terrain"
ROCK_PREFIX = "rock_"
GROUP_TERRAIN = 0
GROUP_ROVER = 1
GROUP_ROCKS = 3


def _bilinear(elev: np.ndarray, col: np.ndarray, row: np.ndarray) -> np.ndarray:
    """Bilinear sample of ``elev[row, col]`` at fractional indices, clamped to the array."""
    h, w = elev.shape
    col = np.clip(np.asarray(col, dtype=np.float64), 0.0, w - 1.0)
    row = np.clip(np.asarray(row, dtype=np.float64), 0.0, h - 1.0)
    c0 = np.minimum(np.floor(col).astype(np.intp), max(w - 2, 0))
    r0 = np.minimum(np.floor(row).astype(np.intp), max(h - 2, 0))
    c1 = np.minimum(c0 + 1, w - 1)
    r1 = np.minimum(r0 + 1, h - 1)
    fc = col - c0
    fr = row - r0
    top = elev[r0, c0] * (1.0 - fc) + elev[r0, c1] * fc
    bot = elev[r1, c0] * (1.0 - fc) + elev[r1, c1] * fc
    return top * (1.0 - fr) + bot * fr


@dataclass(frozen=True)
class TerrainPatch:
    """A cropped window of the site elevation.

    ``elevation_m``: float32 ``[row, col]`` metres, row 0 north. ``mpp``: metres per cell.
    ``center_xy_m``: site-frame ``(x, y)`` of the window centre (pixel ``((W-1)/2, (H-1)/2)``).
    """

    elevation_m: np.ndarray
    mpp: float
    center_xy_m: tuple[float, float] = (0.0, 0.0)
    # The patch's grid frame: its cells, in site metres (made from the fields above).
    frame: GridFrame = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        elev = np.asarray(self.elevation_m)
        if elev.ndim != 2 or min(elev.shape) < 2:
            raise InputError(f"elevation: expected a 2-D array of at least 2x2 cells, "
                             f"got shape {elev.shape}")
        if not np.all(np.isfinite(elev)):
            raise InputError("elevation: expected finite heights in metres, found NaN/inf")
        # An impossible height (an untagged no-data 1e30) would set the hfield's vertical
        # range and flatten the real relief into its float32 steps: never normalise by it.
        wild = int(np.count_nonzero(np.abs(elev) > MAX_ABS_HEIGHT_M))
        if wild:
            raise InputError(f"elevation: {wild} cells beyond +-{MAX_ABS_HEIGHT_M / 1000:g} km "
                             f"are not terrain (no-data?); expected heights in metres")
        if not (np.isfinite(self.mpp) and self.mpp > 0):
            raise InputError(f"mpp: expected a positive cell size in metres, got {self.mpp}")
        object.__setattr__(self, "elevation_m", np.ascontiguousarray(elev, dtype=np.float32))
        object.__setattr__(self, "center_xy_m",
                           (float(self.center_xy_m[0]), float(self.center_xy_m[1])))
        object.__setattr__(self, "frame",
                           GridFrame(self.elevation_m.shape, float(self.mpp), self.center_xy_m))

    @property
    def bounds_m(self) -> tuple[float, float, float, float]:
        """Site-frame ``(xmin, xmax, ymin, ymax)`` of the outer cell centres, metres."""
        return self.frame.bounds_m

    def xy_to_colrow(self, x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Site ``(x, y)`` metres -> fractional ``(col, row)`` of this patch."""
        x, y = np.broadcast_arrays(np.asarray(x_m, dtype=np.float64),
                                   np.asarray(y_m, dtype=np.float64))
        px = self.frame.m_to_px(np.stack([x, y], axis=-1))
        return px[..., 0], px[..., 1]

    def terrain_height_m(self, x_m: np.ndarray | float,
                         y_m: np.ndarray | float) -> np.ndarray | float:
        """Ground height (m) at site ``(x, y)``, bilinear between cell centres, clamped at the
        edges. MuJoCo triangulates each cell instead, so inside a cell the two differ by at
        most a fraction of the cell's local relief; at cell centres they agree exactly."""
        col, row = self.xy_to_colrow(x_m, y_m)
        z = _bilinear(self.elevation_m, col, row)
        return float(z) if np.ndim(z) == 0 else z


@dataclass
class Rocks:
    """Rocks to place: site-frame centres (m), diameters (m), visible heights (m)."""

    x_m: np.ndarray
    y_m: np.ndarray
    diameter_m: np.ndarray
    height_m: np.ndarray

    def __post_init__(self) -> None:
        arrs = [np.atleast_1d(np.asarray(a, dtype=np.float64))
                for a in (self.x_m, self.y_m, self.diameter_m, self.height_m)]
        n = arrs[0].shape
        if any(a.ndim != 1 or a.shape != n for a in arrs):
            raise InputError("rocks: expected x_m, y_m, diameter_m, height_m as 1-D arrays of "
                             f"equal length, got shapes {[a.shape for a in arrs]}")
        if np.any(arrs[2] <= 0) or np.any(arrs[3] <= 0) or not all(
                np.all(np.isfinite(a)) for a in arrs):
            raise InputError("rocks: expected finite positions and positive diameter_m/height_m")
        self.x_m, self.y_m, self.diameter_m, self.height_m = arrs

    def __len__(self) -> int:
        return int(self.x_m.shape[0])

    def subset(self, mask: np.ndarray) -> Rocks:
        """The rocks where ``mask`` is true (a boolean array or an index array)."""
        return Rocks(self.x_m[mask], self.y_m[mask], self.diameter_m[mask], self.height_m[mask])


def corridor_mask(x_m: np.ndarray, y_m: np.ndarray, polyline_xy_m: np.ndarray,
                  width_m: float, margin_m: np.ndarray | float = 0.0) -> np.ndarray:
    """True for points within ``width_m / 2 + margin_m`` (m) of a site-frame polyline
    ``(K, 2)``. Use it to keep only the rocks along a planned corridor when thousands of rock
    geoms slow the step (see bench/bench_physics.py); pass ``margin_m = diameter_m / 2`` to
    keep rocks whose edge, not only centre, reaches the corridor."""
    pts = np.stack([np.asarray(x_m, np.float64).ravel(), np.asarray(y_m, np.float64).ravel()],
                   axis=1)
    line = np.asarray(polyline_xy_m, dtype=np.float64)
    if line.ndim != 2 or line.shape[1] != 2 or len(line) < 1:
        raise InputError(f"polyline: expected a (K, 2) array of site metres, got {line.shape}")
    if not width_m >= 0:
        raise InputError(f"corridor width: expected >= 0 m, got {width_m}")
    reach = width_m / 2.0 + np.broadcast_to(np.asarray(margin_m, np.float64), pts.shape[:1])
    best = np.full(len(pts), np.inf)
    a = line[:-1] if len(line) > 1 else line
    b = line[1:] if len(line) > 1 else line
    # Chunk over segments so the (points x segments) block stays a few MB.
    chunk = max(1, 2_000_000 // max(len(pts), 1))
    for s in range(0, len(a), chunk):
        sa, sb = a[s:s + chunk], b[s:s + chunk]
        d = sb - sa                                           # (S, 2)
        dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)  # (S,)
        rel = pts[:, None, :] - sa[None, :, :]                # (N, S, 2)
        t = np.clip(np.einsum("nsk,sk->ns", rel, d) / dd, 0.0, 1.0)
        off = rel - t[..., None] * d[None, :, :]
        best = np.minimum(best, np.einsum("nsk,nsk->ns", off, off).min(axis=1))
    return np.sqrt(best) <= reach


def add_physics_options(spec: mujoco.MjSpec) -> None:
    """Lunar gravity, 5 ms step, implicitfast (stable with the stiff wheel servos)."""
    spec.option.timestep = TIMESTEP_S
    spec.option.gravity = [0.0, 0.0, -LUNAR_GRAVITY_M_S2]
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # Elliptic friction cones with a high impratio make static friction stiff: with the
    # default pyramidal cones a braked rover slid 0.34 mm/s on a 10 deg slope (0.02 mm/s
    # with these).
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0


@dataclass(frozen=True)
class HfieldData:
    """A patch in MuJoCo's hfield form: data normalised to [0, 1] (row 0 south), as the flat
    list ``add_hfield`` takes, with its vertical scale and base (m). Made once per patch by
    ``hfield_data`` and reused by every world built on it (``RockTiles``): converting
    ~190k heights costs more than compiling the world."""

    userdata: list[float]
    nrow: int
    ncol: int
    zmin_m: float
    zscale_m: float
    base_m: float


def hfield_data(terrain: TerrainPatch) -> HfieldData:
    """The patch as a MuJoCo hfield (see ``HfieldData``)."""
    elev = terrain.elevation_m.astype(np.float64)
    h, w = elev.shape
    zmin = float(elev.min())
    relief = float(elev.max()) - zmin
    # A flat patch still needs a positive vertical scale; its data is then all zeros.
    zscale = max(relief, 1e-3)
    data = np.flipud((elev - zmin) / zscale)  # hfield row 0 is south (-y)
    return HfieldData(data.ravel().tolist(), h, w, zmin, zscale, max(1.0, 0.1 * relief))


def add_terrain(spec: mujoco.MjSpec, terrain: TerrainPatch,
                friction: float = REGOLITH_FRICTION, prepared: HfieldData | None = None) -> None:
    """Add the patch as hfield ``terrain`` and geom ``terrain`` (group 0), site-exact.
    ``prepared``: the patch's ``hfield_data``, if already made."""
    hf = prepared or hfield_data(terrain)
    spec.add_hfield(name=TERRAIN_HFIELD,
                    size=[(hf.ncol - 1) * terrain.mpp / 2.0, (hf.nrow - 1) * terrain.mpp / 2.0,
                          hf.zscale_m, hf.base_m],
                    nrow=hf.nrow, ncol=hf.ncol, userdata=hf.userdata)
    spec.worldbody.add_geom(name=TERRAIN_GEOM, type=mujoco.mjtGeom.mjGEOM_HFIELD,
                            hfieldname=TERRAIN_HFIELD,
                            pos=[terrain.center_xy_m[0], terrain.center_xy_m[1], hf.zmin_m],
                            group=GROUP_TERRAIN, friction=[friction, 0.005, 0.0001],
                            rgba=[0.55, 0.53, 0.5, 1.0])


def add_rocks(spec: mujoco.MjSpec, terrain: TerrainPatch, rocks: Rocks,
              friction: float = REGOLITH_FRICTION, ids: np.ndarray | None = None) -> list[str]:
    """Add each rock as a static half-buried ellipsoid ``rock_<i>`` in group 3; returns names.
    ``i`` is the rock's index in ``rocks``, or ``ids[i]`` when given (a subset of a larger
    table keeps its rocks' names). Which rocks to include (e.g. only those above the rover's
    clearance, or in a corridor) is the caller's filter."""
    ground = np.atleast_1d(terrain.terrain_height_m(rocks.x_m, rocks.y_m))
    names = []
    for i in range(len(rocks)):
        r = rocks.diameter_m[i] / 2.0
        name = f"{ROCK_PREFIX}{i if ids is None else int(ids[i])}"
        spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
                                size=[r, r, rocks.height_m[i]],
                                pos=[rocks.x_m[i], rocks.y_m[i], ground[i]],
                                group=GROUP_ROCKS, friction=[friction, 0.005, 0.0001],
                                rgba=[0.45, 0.4, 0.38, 1.0])
        names.append(name)
    return names


@dataclass
class Arena:
    """Terrain patch plus rocks: the static half of the world. ``build_spec`` makes a fresh
    ``MjSpec`` holding the options, the heightfield and the rocks."""

    terrain: TerrainPatch
    rocks: Rocks | None = None
    friction: float = REGOLITH_FRICTION
    rock_ids: np.ndarray | None = None  # names rock_<rock_ids[i]> (default: rock_<i>)
    hfield: HfieldData | None = None  # the terrain's hfield_data, when shared between worlds
    rock_names: list[str] = field(default_factory=list, init=False)

    def build_spec(self) -> mujoco.MjSpec:
        """A new spec holding only the arena."""
        spec = mujoco.MjSpec()
        spec.modelname = "arena"
        self.populate(spec)
        return spec

    def populate(self, spec: mujoco.MjSpec) -> None:
        """Add the options, the terrain, a light and the rocks to ``spec`` (e.g. one already
        holding the rover entity)."""
        add_physics_options(spec)
        # The default 10 m far plane would clip km-sized terrain in renders.
        spec.visual.map.znear = 0.001
        spec.stat.extent = float(max(self.terrain.elevation_m.shape) * self.terrain.mpp)
        add_terrain(spec, self.terrain, self.friction, self.hfield)
        spec.worldbody.add_light(pos=[0.0, 0.0, 100.0], dir=[0.3, 0.2, -1.0],
                                 type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
        self.rock_names = ([] if self.rocks is None or len(self.rocks) == 0
                           else add_rocks(spec, self.terrain, self.rocks, self.friction,
                                          self.rock_ids))


class HeightfieldView:
    """Ground height read back from a compiled model's hfield (what the simulation holds),
    bilinear between vertices like ``TerrainPatch.terrain_height_m``. The hazard sensor uses
    it for terrain line of sight, so it reads the simulated world rather than any truth
    list."""

    def __init__(self, model: mujoco.MjModel, geom_name: str = TERRAIN_GEOM) -> None:
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, geom_name)
        if gid < 0:
            raise InputError(f"model: expected a heightfield geom named {geom_name!r}")
        hid = int(model.geom_dataid[gid])
        nrow, ncol = int(model.hfield_nrow[hid]), int(model.hfield_ncol[hid])
        adr = int(model.hfield_adr[hid])
        sx, sy, sz, _ = model.hfield_size[hid]
        raw = model.hfield_data[adr:adr + nrow * ncol].reshape(nrow, ncol)
        # Back to the site convention: row 0 north, metres.
        z0 = float(model.geom_pos[gid, 2])
        self.elevation_m = np.flipud(raw).astype(np.float64) * float(sz) + z0
        mpp = 2.0 * float(sx) / (ncol - 1)
        if not np.isclose(2.0 * float(sy) / (nrow - 1), mpp):
            raise InputError("terrain hfield: expected square cells")
        self.frame = GridFrame((nrow, ncol), mpp,
                               (float(model.geom_pos[gid, 0]), float(model.geom_pos[gid, 1])))
        self.center_xy_m = self.frame.center_xy_m
        self.mpp = mpp
        self.geom_id = gid

    def height_m(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Ground height (m) at site ``(x, y)`` (arrays broadcast), clamped at the edges."""
        x, y = np.broadcast_arrays(np.asarray(x_m, np.float64), np.asarray(y_m, np.float64))
        px = self.frame.m_to_px(np.stack([x, y], axis=-1))
        return _bilinear(self.elevation_m, px[..., 0], px[..., 1])

    def inside(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """True where ``(x, y)`` lies over the heightfield."""
        hx, hy = (self.frame.cols - 1) * self.mpp / 2, (self.frame.rows - 1) * self.mpp / 2
        return ((np.abs(np.asarray(x_m) - self.center_xy_m[0]) <= hx)
                & (np.abs(np.asarray(y_m) - self.center_xy_m[1]) <= hy))
