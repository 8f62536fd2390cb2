"""The drive's own records, kept as it runs: per-step columns (numpy, for columnar logging),
the sensor rays at a reduced rate and the routes followed, and ``write_track`` that saves them
as ``track.npz``.

Units: m, s, rad.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from planner.core.atomic import atomic_write_with

STEP_FIELDS = ("t_s", "x_m", "y_m", "z_m", "yaw_rad", "speed_m_s", "tilt_rad", "odometer_m",
               "dist_to_goal_m", "v_cmd_m_s", "omega_cmd_rad_s", "cross_track_m")
_STEP_INDEX = {k: i for i, k in enumerate(STEP_FIELDS)}


class StepLog:
    """Per-control-step records as growable float64 columns (``STEP_FIELDS``). ``arrays()``
    gives trimmed views, ready for ``rr.send_columns``."""

    def __init__(self, capacity: int = 4096) -> None:
        self._n = 0
        # One (fields, capacity) block: a step is one column assignment (this runs at 20 Hz),
        # and each field's column is a contiguous row.
        self._buf = np.empty((len(STEP_FIELDS), max(capacity, 16)))

    def __len__(self) -> int:
        return self._n

    def append(self, *values: float) -> None:
        """One row, values in ``STEP_FIELDS`` order."""
        n = self._n
        if n == self._buf.shape[1]:
            self._buf = np.concatenate([self._buf, np.empty_like(self._buf)], axis=1)
        self._buf[:, n] = values
        self._n = n + 1

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: self._buf[i, :self._n] for i, k in enumerate(STEP_FIELDS)}

    def __getattr__(self, name: str) -> np.ndarray:
        if name in _STEP_INDEX:
            return self._buf[_STEP_INDEX[name], :self._n]
        raise AttributeError(name)


@dataclass
class RayLog:
    """Hazard-sensor rays at a reduced rate: scan times (K,), origins (K, 3) and hit points
    (K, N, 3) float32, NaN where a ray hit nothing within range."""

    t_s: list[float] = field(default_factory=list)
    origins: list[np.ndarray] = field(default_factory=list)
    points: list[np.ndarray] = field(default_factory=list)

    def add(self, t_s: float, origin: np.ndarray, points: np.ndarray) -> None:
        self.t_s.append(float(t_s))
        self.origins.append(np.asarray(origin, dtype=np.float32))
        self.points.append(np.asarray(points, dtype=np.float32))

    def arrays(self) -> dict[str, np.ndarray]:
        if not self.t_s:
            return {"t_s": np.zeros(0), "origins": np.zeros((0, 3), np.float32),
                    "points": np.zeros((0, 0, 3), np.float32)}
        return {"t_s": np.asarray(self.t_s), "origins": np.stack(self.origins),
                "points": np.stack(self.points)}


@dataclass
class Route:
    """A route the rover followed from ``t_s`` on: waypoints (m, 2) site metres."""

    t_s: float
    polyline_xy_m: np.ndarray
    length_m: float
    cause: str  # "plan" or "replan"



def write_track(path: str | Path, steps: StepLog, rays: RayLog, routes: list[Route]) -> Path:
    """Per-step columns, rays and routes as one ``.npz`` (atomically), for later logging."""
    cols: dict[str, np.ndarray] = {f"step_{k}": v for k, v in steps.arrays().items()}
    cols.update({f"ray_{k}": v for k, v in rays.arrays().items()})
    for i, r in enumerate(routes):
        cols[f"route_{i:03d}_xy_m"] = np.asarray(r.polyline_xy_m)
    cols["route_t_s"] = np.array([r.t_s for r in routes])
    return atomic_write_with(path, lambda tmp: np.savez_compressed(tmp, **cols))
