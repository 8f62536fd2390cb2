"""The world: an arena (terrain, rocks) with the rover entity attached, compiled into one
``MjModel`` through ``MjSpec``. The model is static once built; everything that changes during
a run (rover state, wheel commands, time) lives in ``data``.

The mission loop (the task, dm_control sense) is written on top of this: place the rover,
command it through ``world.rover``, ``step``, read sensors.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from planner.errors import InputError
from sim.arena import Arena, HeightfieldView
from sim.assets import model_path
from sim.rover import FREE_JOINT, WHEELS, Rover
from sim.sensors import HazardSensor, HazardSensorConfig


def _quat_from_zyx(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """(w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


class World:
    """Arena + rover compiled together. ``model`` is static; ``data`` holds the state."""

    def __init__(self, arena: Arena, rover_xml: Path | str | None = None) -> None:
        self.arena = arena
        # The rover's MJCF is the base spec and the arena is added into it, so the rover
        # keeps its own names (wheel_fl, imu_quat, ...) with no attach prefix; place_rover
        # sets its pose in data.
        spec = mujoco.MjSpec.from_file(str(rover_xml or model_path("rover.xml")))
        spec.modelname = "world"
        arena.populate(spec)
        self.spec = spec
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.rover = Rover(self.model, self.data)
        self.hfield = HeightfieldView(self.model)
        mujoco.mj_forward(self.model, self.data)

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    @property
    def timestep_s(self) -> float:
        return float(self.model.opt.timestep)

    def terrain_height_m(self, x_m: np.ndarray | float,
                         y_m: np.ndarray | float) -> np.ndarray | float:
        """Ground height (m) at site ``(x, y)``: the arena's bilinear terrain helper."""
        return self.arena.terrain.terrain_height_m(x_m, y_m)

    def place_rover(self, x_m: float, y_m: float, yaw_rad: float = 0.0,
                    drop_m: float = 0.01, settle_s: float = 0.0) -> None:
        """Reset the state and set the rover at site ``(x, y)`` facing ``yaw_rad`` (CCW from
        east), pitched and rolled to the ground plane under its wheels, its wheels ``drop_m``
        above the ground, at rest and braked; then optionally simulate ``settle_s`` seconds
        braked so contacts settle."""
        if not self.hfield.inside(x_m, y_m):
            raise InputError(f"rover start: ({x_m:.2f}, {y_m:.2f}) m is outside the terrain "
                             f"patch {self.arena.terrain.bounds_m}")
        rv = self.rover
        mujoco.mj_resetData(self.model, self.data)
        # Ground plane under the wheel footprint: heights at the four contact points.
        hx, hy = rv.wheelbase_m / 2.0, rv.track_m / 2.0
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        local = np.array([[hx, hy], [hx, -hy], [-hx, hy], [-hx, -hy]])
        wx = x_m + c * local[:, 0] - s * local[:, 1]
        wy = y_m + s * local[:, 0] + c * local[:, 1]
        z = np.asarray(self.terrain_height_m(wx, wy), dtype=np.float64)
        front, rear = z[:2].mean(), z[2:].mean()
        left, right = z[[0, 2]].mean(), z[[1, 3]].mean()
        pitch = -math.atan2(front - rear, rv.wheelbase_m)  # nose up is negative about +y
        roll = math.atan2(left - right, rv.track_m)
        quat = _quat_from_zyx(yaw_rad, pitch, roll)
        # Axle centre sits one wheel radius along the body z axis above the mean ground.
        r = np.empty(9)
        mujoco.mju_quat2Mat(r, quat)
        up = r.reshape(3, 3)[:, 2]
        centre = np.array([x_m, y_m, z.mean()]) + up * (rv.axle_height_m + drop_m)
        free = self.model.joint(FREE_JOINT)
        a = int(free.qposadr[0])
        self.data.qpos[a:a + 3] = centre
        self.data.qpos[a + 3:a + 7] = quat
        mujoco.mj_forward(self.model, self.data)
        rv.hold()
        if settle_s > 0:
            self.step(round(settle_s / self.timestep_s))

    def hazard_sensor(self, config: HazardSensorConfig | None = None) -> HazardSensor:
        """A forward hazard sensor on this world's rover."""
        return HazardSensor(self.model, self.data, self.rover, config, self.hfield)

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps (``n * timestep_s`` seconds)."""
        if n > 0:
            mujoco.mj_step(self.model, self.data, nstep=n)

    def forward(self) -> None:
        """Recompute derived quantities (positions, sensors, contacts) without stepping."""
        mujoco.mj_forward(self.model, self.data)


__all__ = ["WHEELS", "World"]
