"""What a mission replay draws, as plain arrays: no rerun here (the logging modules of
``sim.replay`` log it).

- :class:`SimLog` (built by :func:`sim_log_from` from ``sim.episode.MissionResult``) and
  :class:`Terrain`: the drive and the ground it ran on;
- :func:`terrain_mesh`: the decimated truth terrain, coloured by the orbital image;
- the small conversions the logging modules share (map coordinates, lines set on the terrain,
  yaw quaternions, the growing track's rows, the crop around the drive).

Map coordinates: rerun puts pixel ``(i, j)`` of an image on the square ``[i, i+1] x [j, j+1]``,
so its centre is at ``i + 0.5``; ``planner.core.frames`` puts pixel centres at integers. Every 2-D
overlay is therefore shifted by half a pixel (``map_xy``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import ndimage

from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.core.raster import to_uint8

if TYPE_CHECKING:
    from planner.mission import Plan

LINE_LIFT_M = 0.3  # routes float this far above the mesh so the terrain does not hide them


@dataclass(frozen=True)
class ReplayOptions:
    """Size knobs. ``terrain_step_m``: mesh vertex spacing (coarsened further until the mesh
    has at most ``terrain_max_vertices``); ``terrain_margin_m``: crop margin around everything
    driven or planned; ``track_rows``: at most this many rows of the growing track;
    ``track_points``: at most this many points in one row; ``jpeg_quality``: the orbital image."""

    terrain_step_m: float = 2.0
    terrain_max_vertices: int = 250_000
    terrain_margin_m: float = 60.0
    track_rows: int = 400
    track_points: int = 2000
    jpeg_quality: int = 85


@dataclass
class ReplanEvent:
    """One replan during the drive: when, where (site m), the remaining route length before
    and after (m), and why."""

    time_s: float
    xy_m: tuple[float, float]
    old_remaining_m: float
    new_remaining_m: float
    reason: str = ""


@dataclass
class Terrain:
    """A grid of truth elevation: ``elevation_m[row, col]`` (row 0 north), ``mpp`` m a cell,
    centred (``GridFrame`` sense) at site ``center_xy_m``. Both a scene (centre 0, 0) and the
    simulator's cropped ``TerrainPatch`` fit."""

    elevation_m: np.ndarray
    mpp: float
    center_xy_m: tuple[float, float] = (0.0, 0.0)

    @property
    def frame(self) -> GridFrame:
        return GridFrame(tuple(self.elevation_m.shape), float(self.mpp))

    def to_px(self, xy_m: np.ndarray) -> np.ndarray:
        return self.frame.m_to_px(np.asarray(xy_m, np.float64) - np.asarray(self.center_xy_m))

    def to_m(self, colrow: np.ndarray) -> np.ndarray:
        return self.frame.px_to_m(colrow) + np.asarray(self.center_xy_m)

    def height_m(self, xy_m: np.ndarray) -> np.ndarray:
        """Bilinear elevation (m) at site ``(x, y)``, clamped at the edges."""
        cr = self.to_px(np.asarray(xy_m, np.float64).reshape(-1, 2))
        return ndimage.map_coordinates(self.elevation_m, [cr[:, 1], cr[:, 0]], order=1,
                                       mode="nearest")


@dataclass
class SimLog:
    """What the replay takes from a simulated run, as plain arrays: per control step (``n``,)
    records, the routes (the first is the plan), replans, first detections, sensor rays
    (``rays_points_m`` ``(k, m, 3)``, NaN where a ray hit nothing) and the verdict. Site metres
    ENU, seconds, radians. :func:`sim_log_from` builds one from ``sim.episode.MissionResult``."""

    time_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    yaw_rad: np.ndarray
    speed_m_s: np.ndarray
    tilt_rad: np.ndarray
    odometer_m: np.ndarray
    distance_to_goal_m: np.ndarray
    route_time_s: list[float] = field(default_factory=list)
    routes_xy_m: list[np.ndarray] = field(default_factory=list)
    replans: list[ReplanEvent] = field(default_factory=list)
    # First detections: time (s), centre (x, y) m, diameter m, height m, hidden from orbit.
    detect_time_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    detect_xy_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    detect_diameter_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    detect_height_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    detect_hidden: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    rays_time_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rays_origin_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    rays_points_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    verdict: str = ""
    verdict_ok: bool | None = None
    terrain: Terrain | None = None  # what the rover drove on (else the scene's)

    def __post_init__(self) -> None:
        self.time_s = np.asarray(self.time_s, dtype=np.float64)
        n = len(self.time_s)
        for name in ("x_m", "y_m", "z_m", "yaw_rad", "speed_m_s", "tilt_rad", "odometer_m",
                     "distance_to_goal_m"):
            a = np.asarray(getattr(self, name), dtype=np.float64)
            if a.shape != (n,):
                raise InputError(f"sim log: {name} must have shape ({n},) like time_s, "
                                 f"got {a.shape}")
            setattr(self, name, a)
        if n and np.any(np.diff(self.time_s) < 0):
            raise InputError("sim log: time_s must be non-decreasing seconds")
        if len(self.route_time_s) != len(self.routes_xy_m):
            raise InputError("sim log: one route time per route")

    @property
    def steps(self) -> int:
        return len(self.time_s)

    @property
    def xyz_m(self) -> np.ndarray:
        return np.stack([self.x_m, self.y_m, self.z_m], axis=1)


def sim_log_from(sim: Any) -> SimLog:
    """A :class:`SimLog` from ``sim.episode.MissionResult`` (its ``steps`` ``StepLog``, ``rays``
    ``RayLog``, ``routes``, ``report`` ``SimReport`` and ``terrain``); a ``SimLog`` passes
    through."""
    if isinstance(sim, SimLog):
        return sim
    need = ("steps", "rays", "routes", "report")
    if not all(hasattr(sim, k) for k in need):
        raise InputError(f"sim: expected a sim.episode.MissionResult (with {', '.join(need)}) or "
                         f"a SimLog, got {type(sim).__name__}")
    st = sim.steps.arrays()
    ra = sim.rays.arrays()
    rep = sim.report
    det = list(rep.detections)
    patch = getattr(sim, "terrain", None)
    terrain = None if patch is None else Terrain(np.asarray(patch.elevation_m), float(patch.mpp),
                                                 tuple(patch.center_xy_m))
    return SimLog(
        time_s=st["t_s"], x_m=st["x_m"], y_m=st["y_m"], z_m=st["z_m"], yaw_rad=st["yaw_rad"],
        speed_m_s=st["speed_m_s"], tilt_rad=st["tilt_rad"], odometer_m=st["odometer_m"],
        distance_to_goal_m=st["dist_to_goal_m"],
        route_time_s=[float(r.t_s) for r in sim.routes],
        routes_xy_m=[np.asarray(r.polyline_xy_m, np.float64) for r in sim.routes],
        replans=[ReplanEvent(float(r.t_s), (float(r.x_m), float(r.y_m)),
                             float(r.old_remaining_m), float(r.new_remaining_m), str(r.reason))
                 for r in rep.replans],
        detect_time_s=np.array([d.t_s for d in det], np.float64),
        detect_xy_m=np.array([[d.x_m, d.y_m] for d in det], np.float64).reshape(-1, 2),
        detect_diameter_m=np.array([d.diameter_m for d in det], np.float64),
        detect_height_m=np.array([d.height_m for d in det], np.float64),
        detect_hidden=np.array([bool(d.hidden) for d in det], bool),
        rays_time_s=ra["t_s"], rays_origin_m=ra["origins"], rays_points_m=ra["points"],
        verdict=f"{rep.verdict} ({'PASS' if rep.passed else 'FAIL'}): {rep.reason}",
        verdict_ok=bool(rep.passed), terrain=terrain)


# --------------------------------------------------------------------------------------------
# small helpers


def map_xy(colrow: np.ndarray) -> np.ndarray:
    """Pixel ``(col, row)`` (centres at integers) -> rerun image coordinates (centres at +0.5)."""
    return np.asarray(colrow, dtype=np.float32).reshape(-1, 2) + np.float32(0.5)


def rc_xy(rc: np.ndarray) -> np.ndarray:
    """Cells ``(row, col)`` -> rerun image coordinates."""
    return map_xy(np.asarray(rc, dtype=np.float64).reshape(-1, 2)[:, ::-1])


def closed(xy: np.ndarray) -> np.ndarray:
    return np.vstack([xy, xy[:1]]) if len(xy) else xy


def finite_or_nan(a: Sequence[float]) -> np.ndarray:
    """Energies may be inf (unreachable pair); a plot wants NaN there (a gap), not inf."""
    v = np.asarray(a, dtype=np.float64)
    return np.where(np.isfinite(v), v, np.nan)


def terrain_of(scene: Any | None, sim: SimLog | None) -> Terrain | None:
    """The elevation to draw and to set lines on: the simulator's own crop if it kept one,
    else the scene's truth."""
    if sim is not None and sim.terrain is not None:
        return sim.terrain
    if scene is not None:
        return Terrain(np.asarray(scene.elevation_m), float(scene.frame.mpp))
    return None


def with_z(terrain: Terrain | None, xy_m: np.ndarray, lift_m: float = LINE_LIFT_M
           ) -> np.ndarray:
    """``(n, 2)`` site metres -> ``(n, 3)`` float32 on the terrain (z = 0 without one)."""
    xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
    z = np.zeros(len(xy)) if terrain is None else terrain.height_m(xy)
    return np.column_stack([xy, z + lift_m]).astype(np.float32)


def yaw_quat_xyzw(yaw: np.ndarray) -> np.ndarray:
    h = 0.5 * np.asarray(yaw, dtype=np.float64)
    z = np.zeros_like(h)
    return np.stack([z, z, np.sin(h), np.cos(h)], axis=1)


def rows_for(n: int, max_rows: int) -> np.ndarray:
    """Up to ``max_rows`` step indices, evenly spaced, always including the last step."""
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    k = min(n, max(max_rows, 1))
    return np.unique(np.rint(np.linspace(0, n - 1, k)).astype(np.int64))


def terrain_mesh(terrain: Terrain, image: np.ndarray, image_frame: GridFrame,
                 bounds_xy_m: tuple[float, float, float, float],
                 opts: ReplayOptions | None = None) -> dict[str, np.ndarray]:
    """A decimated ``Mesh3D`` of ``terrain`` inside site ``bounds_xy_m`` (xmin, xmax, ymin, ymax
    metres), each vertex coloured by the orbital ``image`` (on ``image_frame``) grey level at its
    site position.

    Returns ``vertex_positions`` (v, 3) float32 m, ``triangle_indices`` (t, 3) uint32,
    ``vertex_colors`` (v, 3) uint8 and the vertex spacing ``step_px`` (terrain cells).
    """
    opts = opts or ReplayOptions()
    rows_n, cols_n = terrain.elevation_m.shape
    xmin, xmax, ymin, ymax = bounds_xy_m
    (c0, r0), (c1, r1) = terrain.to_px(np.array([[xmin, ymax], [xmax, ymin]]))
    c0, r0 = max(int(np.floor(c0)), 0), max(int(np.floor(r0)), 0)
    c1, r1 = min(int(np.ceil(c1)), cols_n - 1), min(int(np.ceil(r1)), rows_n - 1)
    if c1 <= c0 or r1 <= r0:
        raise InputError(f"terrain crop {bounds_xy_m} m lies outside the terrain")
    step = max(1, round(opts.terrain_step_m / terrain.mpp))
    while ((r1 - r0) // step + 1) * ((c1 - c0) // step + 1) > opts.terrain_max_vertices:
        step += 1
    rr_, cc = np.meshgrid(np.arange(r0, r1 + 1, step), np.arange(c0, c1 + 1, step),
                          indexing="ij")
    xy = terrain.to_m(np.stack([cc, rr_], axis=-1).astype(np.float64)).reshape(-1, 2)
    z = terrain.elevation_m[rr_, cc].reshape(-1)
    pos = np.column_stack([xy, z]).astype(np.float32)
    img = np.asarray(image)
    img8 = img if img.dtype == np.uint8 else to_uint8(img)
    pc = np.rint(image_frame.m_to_px(xy)).astype(np.int64)
    pc[:, 0] = np.clip(pc[:, 0], 0, image_frame.cols - 1)
    pc[:, 1] = np.clip(pc[:, 1], 0, image_frame.rows - 1)
    grey = img8[pc[:, 1], pc[:, 0]]
    colors = np.repeat(grey[:, None], 3, axis=1).astype(np.uint8)
    h, w = rr_.shape
    v = np.arange(h * w, dtype=np.uint32).reshape(h, w)
    a, b, c, d = v[:-1, :-1], v[:-1, 1:], v[1:, :-1], v[1:, 1:]
    # Row index grows southward, so (a, c, b) winds counter-clockwise seen from above.
    tri = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3),
                          np.stack([b, c, d], -1).reshape(-1, 3)])
    return {"vertex_positions": pos, "triangle_indices": tri, "vertex_colors": colors,
            "step_px": np.array(step)}


def sim_bounds(plan: Plan, sim: SimLog, margin_m: float) -> tuple[float, float, float, float]:
    pts = [plan.waypoints_m, sim.xyz_m[:, :2], *[np.reshape(r, (-1, 2)) for r in sim.routes_xy_m]]
    allp = np.concatenate([p for p in pts if len(p)])
    lo, hi = allp.min(axis=0) - margin_m, allp.max(axis=0) + margin_m
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])

