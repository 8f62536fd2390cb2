"""The rover entity (dm_control sense): named accessors over a compiled world's model and data
for the four-wheel skid-steer rover of ``models/rover.xml``.

Every id is resolved from a name once, in ``__init__``; nothing indexes by position in the
model. Units: m, s, rad. The world frame is the site frame (x east, y north, z up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from sim.arena import GROUP_ROCKS, ROCK_PREFIX
from sim.assets import model_path

WHEELS = ("fl", "fr", "rl", "rr")
LEFT = ("fl", "rl")
RIGHT = ("fr", "rr")
CHASSIS_BODY = "chassis"
# Skid-steer track scaling. Four fixed wheels must scrub sideways to turn, and MuJoCo's soft
# friction loses more to that scrub than a Coulomb point-contact model (which predicts a yaw
# rate of b^2 / (a^2 + b^2) = 0.59 of the no-slip value for this geometry): measured on flat
# regolith at dt = 5 ms the yaw rate was 0.26-0.35 of (vR - vL) / track for turns in place and
# on the move. 3.3 brings it to 0.85-0.95 (in place) and 1.0-1.15 (driving at 0.5 m/s);
# a path follower should still close the loop on heading. (Part of the loss: while the wheels
# slide sideways MuJoCo's convex contact model lifts them, so they chatter at ~0.2 mm; seen
# on a plane too, and under Earth gravity, so it is the contact model, not the hfield.)
SKID_FACTOR = 3.3
FREE_JOINT = "chassis_free"


@dataclass(frozen=True)
class Pose:
    """Chassis origin (centre of the axles) in site metres, and heading (rad, CCW from east)."""

    x: float
    y: float
    z: float
    yaw: float


@dataclass(frozen=True)
class Encoders:
    """Wheel angles (rad) and speeds (rad/s), ordered as ``WHEELS`` (fl, fr, rl, rr)."""

    pos_rad: np.ndarray
    vel_rad_s: np.ndarray


@dataclass(frozen=True)
class Imu:
    """Chassis IMU: orientation quaternion (w, x, y, z; body to world), body-frame angular
    rate (rad/s) and specific force (m/s^2; reads +g up when at rest)."""

    quat: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray


def rover_clearance_m(rover_xml: Path | str | None = None) -> float:
    """Ground clearance (m) of the rover model on flat ground, without building a world: for
    choosing which rocks matter (taller than this) before the arena is built."""
    spec = mujoco.MjSpec.from_file(str(rover_xml or model_path("rover.xml")))
    m = spec.compile()
    box = m.geom("chassis_box")
    return float(m.geom("wheel_fl").size[0] + box.pos[2] - box.size[2])


class Rover:
    """Named accessors and commands for the rover inside a compiled world."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.model = model
        self.data = data
        self.body_id = model.body(CHASSIS_BODY).id
        free = model.joint(FREE_JOINT)
        self._qadr = int(free.qposadr[0])
        self._vadr = int(free.dofadr[0])
        self._act = {w: model.actuator(f"wheel_{w}").id for w in WHEELS}
        self._act_adr = {w: int(model.actuator_actadr[i]) for w, i in self._act.items()}
        self._left_ids = tuple(self._act[w] for w in LEFT)
        self._right_ids = tuple(self._act[w] for w in RIGHT)
        self._jnt_qadr = {w: int(model.joint(f"wheel_{w}").qposadr[0]) for w in WHEELS}
        self._sens = {name: (int(model.sensor(name).adr[0]), int(model.sensor(name).dim[0]))
                      for name in ("imu_quat", "imu_gyro", "imu_accel",
                                   *(f"enc_{w}_{k}" for w in WHEELS for k in ("pos", "vel")))}
        wheel_geom = model.geom("wheel_fl")
        self.wheel_radius_m = float(wheel_geom.size[0])
        fl = model.body("wheel_fl").pos
        self.track_m = 2.0 * abs(float(fl[1]))  # wheel centre to wheel centre, across
        self.wheelbase_m = 2.0 * abs(float(fl[0]))
        box = model.geom("chassis_box")
        # Ground clearance on flat ground: axles sit one wheel radius up.
        self.clearance_m = self.wheel_radius_m + float(box.pos[2] - box.size[2])
        self.axle_height_m = self.wheel_radius_m
        self.max_wheel_speed_rad_s = float(model.actuator_ctrlrange[self._act["fl"], 1])
        # Effective track = track_m * skid_factor (see SKID_FACTOR); a run may recalibrate it.
        self.skid_factor = SKID_FACTOR
        # The rover's geoms (chassis and wheels) and the rock geoms, for contact attribution.
        bodies = {self.body_id, *(model.body(f"wheel_{w}").id for w in WHEELS)}
        self.geom_ids = np.flatnonzero(np.isin(model.geom_bodyid, list(bodies)))
        is_rover = np.zeros(model.ngeom, dtype=bool)
        is_rover[self.geom_ids] = True
        self._is_rover_geom = is_rover
        is_rock = np.zeros(model.ngeom, dtype=bool)
        for g in np.flatnonzero(model.geom_group == GROUP_ROCKS):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, int(g)) or ""
            is_rock[g] = name.startswith(ROCK_PREFIX)
        self.is_rock_geom = is_rock
        self._rock_set = frozenset(np.flatnonzero(is_rock).tolist())
        self._held = False
        # Hot-path views and index lists (the mission reads the state every control step:
        # numpy views are made once, and small reads go through tolist()).
        self._xpos = data.xpos[self.body_id]
        self._xmat = data.xmat[self.body_id]
        self._lin_vel = data.qvel[self._vadr:self._vadr + 3]
        self._wheel_q = np.array([self._jnt_qadr[w] for w in WHEELS], dtype=np.intp)
        self._wheel_a = np.array([self._act_adr[w] for w in WHEELS], dtype=np.intp)

    # ---- state -----------------------------------------------------------------------------
    def _sensor(self, name: str) -> np.ndarray:
        adr, dim = self._sens[name]
        return self.data.sensordata[adr:adr + dim].copy()

    @property
    def xmat(self) -> np.ndarray:
        """Body-to-world rotation matrix (3, 3)."""
        return self.data.xmat[self.body_id].reshape(3, 3).copy()

    @property
    def pose(self) -> Pose:
        x, y, z = self._xpos.tolist()
        r = self._xmat.tolist()
        # Heading of the body x axis projected on the ground plane.
        return Pose(x, y, z, math.atan2(r[3], r[0]))

    def state(self) -> tuple[float, float, float, float, float, float]:
        """``(x, y, z, yaw, tilt, forward speed)`` in one read (m, rad, m/s): ``pose``,
        ``tilt_rad`` and ``forward_speed_m_s`` together, for a loop that needs all of them
        every control step (plain floats, no arrays made)."""
        x, y, z = self._xpos.tolist()
        r = self._xmat.tolist()
        vx, vy, vz = self._lin_vel.tolist()
        return (x, y, z, math.atan2(r[3], r[0]), math.acos(max(-1.0, min(1.0, r[8]))),
                r[0] * vx + r[3] * vy + r[6] * vz)

    @property
    def velocity(self) -> np.ndarray:
        """Linear velocity of the chassis origin, world frame, m/s."""
        return self.data.qvel[self._vadr:self._vadr + 3].copy()

    @property
    def angular_velocity(self) -> np.ndarray:
        """Angular velocity of the chassis, body frame, rad/s (free-joint convention)."""
        return self.data.qvel[self._vadr + 3:self._vadr + 6].copy()

    @property
    def forward_speed_m_s(self) -> float:
        """Speed along the body x axis, m/s."""
        return float(self.xmat[:, 0] @ self.velocity)

    @property
    def yaw_rate_rad_s(self) -> float:
        """Rate of turn about world z, rad/s."""
        return float((self.xmat @ self.angular_velocity)[2])

    @property
    def tilt_rad(self) -> float:
        """Angle between body z and world z, rad."""
        return math.acos(max(-1.0, min(1.0, float(self._xmat[8]))))

    @property
    def encoders(self) -> Encoders:
        return Encoders(
            pos_rad=np.array([self._sensor(f"enc_{w}_pos")[0] for w in WHEELS]),
            vel_rad_s=np.array([self._sensor(f"enc_{w}_vel")[0] for w in WHEELS]),
        )

    @property
    def imu(self) -> Imu:
        return Imu(quat=self._sensor("imu_quat"), gyro_rad_s=self._sensor("imu_gyro"),
                   accel_m_s2=self._sensor("imu_accel"))

    @property
    def held(self) -> bool:
        """True while the brake is latched (after ``hold()``, until the next command)."""
        return self._held

    @held.setter
    def held(self, value: bool) -> None:
        # Only for moving the state to another world (World.copy_state): hold() latches.
        self._held = bool(value)

    # ---- commands --------------------------------------------------------------------------
    def set_wheel_speeds(self, left_rad_s: float, right_rad_s: float) -> None:
        """Command left and right wheel speeds (rad/s, + drives forward), clipped to the
        actuator range."""
        lim = self.max_wheel_speed_rad_s
        # Plain min/max: this runs every control step and np.clip on scalars costs ~us.
        left = min(max(float(left_rad_s), -lim), lim)
        right = min(max(float(right_rad_s), -lim), lim)
        ctrl = self.data.ctrl
        for i in self._left_ids:
            ctrl[i] = left
        for i in self._right_ids:
            ctrl[i] = right
        self._held = False
        self.release_windup()

    def wheel_speeds_for(self, v_m_s: float, omega_rad_s: float) -> tuple[float, float]:
        """Skid-steer kinematics: body speed (m/s) and yaw rate (rad/s, CCW) -> left, right
        wheel speeds (rad/s)."""
        half = 0.5 * self.track_m * self.skid_factor
        return ((v_m_s - omega_rad_s * half) / self.wheel_radius_m,
                (v_m_s + omega_rad_s * half) / self.wheel_radius_m)

    def drive(self, v_m_s: float, omega_rad_s: float) -> None:
        """Drive at forward speed ``v_m_s`` (m/s) and yaw rate ``omega_rad_s`` (rad/s, CCW)."""
        self.set_wheel_speeds(*self.wheel_speeds_for(v_m_s, omega_rad_s))

    def hold(self) -> None:
        """Brake: zero wheel speed, and latch each wheel's servo target at its present angle
        (discarding any lag built up while driving or stalled), so the wheels hold position."""
        for w in WHEELS:
            self.data.ctrl[self._act[w]] = 0.0
            self.data.act[self._act_adr[w]] = self.data.qpos[self._jnt_qadr[w]]
        self._held = True

    def release_windup(self, max_lag_rad: float = 0.5) -> None:
        """Anti-windup: keep each wheel's servo target within ``max_lag_rad`` of its angle, so a
        wheel stalled against a rock does not store a long unwind. ``set_wheel_speeds`` and
        ``drive`` call it; 0.5 rad of lag already saturates the 10 N m torque limit, so it
        never limits normal driving."""
        # One fancy-index read and write for the four wheels (called every control step).
        q = self.data.qpos[self._wheel_q]
        act = self.data.act
        act[self._wheel_a] = np.minimum(np.maximum(act[self._wheel_a], q - max_lag_rad),
                                        q + max_lag_rad)

    # ---- contacts --------------------------------------------------------------------------
    def touching_rock(self) -> bool:
        """True when any contact this step pairs a rover geom with a rock (penetrating or
        within the contact margin; ``rock_contacts`` applies the penetration test). A cheap
        first check for every control step: most steps have only the wheel-ground contacts."""
        n = self.data.ncon
        if n == 0:
            return False
        # A handful of contacts: a set lookup per geom beats numpy fancy indexing here.
        rock = self._rock_set
        return any(a in rock or b in rock for a, b in self.data.contact.geom[:n].tolist())

    def rock_contacts(self) -> list[int]:
        """Geom ids of the rocks touched (penetrating contact) by any rover geom this step,
        sorted, unique. Names: ``mujoco.mj_id2name(model, mjOBJ_GEOM, id)`` = ``rock_<i>``."""
        n = self.data.ncon
        if n == 0:
            return []
        con = self.data.contact
        g1 = np.asarray(con.geom1[:n])
        g2 = np.asarray(con.geom2[:n])
        touching = np.asarray(con.dist[:n]) <= 0.0
        hit1 = touching & self._is_rover_geom[g2] & self.is_rock_geom[g1]
        hit2 = touching & self._is_rover_geom[g1] & self.is_rock_geom[g2]
        return sorted({int(g) for g in np.concatenate([g1[hit1], g2[hit2]])})

    def rock_contact_indices(self) -> list[int]:
        """Like ``rock_contacts`` but the rocks' indices ``i`` in the arena's rock arrays."""
        out = []
        for g in self.rock_contacts():
            name = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, g)
            out.append(int(name[len(ROCK_PREFIX):]))
        return out
