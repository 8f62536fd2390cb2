<!--
  Four-wheel skid-steer rover of the paper's class (Lavin; the CMU/Astrobotic GLXP rover):
  1.0 m long x 0.96 m wide over the wheels, 40 kg, wheels of radius 0.15 m, 0.18 m ground
  clearance. This file is the entity only: gravity, timestep, integrator and friction of the
  ground belong to the arena (sim/arena.py) and are set when sim/world.py attaches it.

  Frames: the chassis body origin is the centre of the four axles (0.15 m above flat ground at
  rest); body x forward, y left, z up. Wheels spin about +y, so a positive wheel speed drives
  the rover forward.

  Drive and brake: each wheel has ONE actuator, an `intvelocity` servo (a motor with integral
  action). Its control is a wheel speed (rad/s); the activation integrates it into a target
  angle and a stiff PD servo tracks that angle under a 10 N m torque limit. So the wheel speed
  has no steady-state error under load, and a zero command latches the wheel angle: that is
  the brake (a plain `velocity` actuator is no brake; it creeps downhill, see NOTES).
  sim/rover.py resets the activation to the measured angle when braking, and keeps it within
  0.5 rad of the angle on every drive command (anti-windup), so a torque-limited wheel does not
  unwind an accumulated error later. Wheel-ground friction (~2 N m at the wheel) is well under
  the 10 N m limit, so on open ground a wheel slips before it stalls.

  Geom groups: 1 = rover (so ray casts exclude it by group), 0 = terrain, 3 = rocks.
-->
<mujoco model="rover">
  <default>
    <default class="rover">
      <geom group="1" friction="0.85 0.005 0.0001"/>
      <default class="wheel">
        <!-- 2 kg, 0.12 m wide; the cylinder axis (local z) is turned onto the axle (y). -->
        <geom type="cylinder" size="0.15 0.06" zaxis="0 1 0" mass="2" rgba="0.25 0.25 0.25 1"/>
        <!-- Armature: the reflected inertia of a geared hub motor; it also keeps the stiff
             position servo stable at the 5 ms step. -->
        <joint type="hinge" axis="0 1 0" armature="0.05" damping="0.02"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="chassis" childclass="rover">
      <freejoint name="chassis_free"/>
      <!-- 0.8 x 0.6 x 0.22 m box, 32 kg: its inertia follows from the box (uniform density).
           Bottom at 0.03 m above the axles = 0.18 m ground clearance. -->
      <geom name="chassis_box" type="box" size="0.40 0.30 0.11" pos="0 0 0.14" mass="32"
            rgba="0.85 0.75 0.45 1"/>
      <site name="imu" pos="0 0 0.14" size="0.02"/>
      <!-- Hazcam pairs (sim/sensors.py), as MER's (Maki et al. 2003): on a bracket at the
           chassis front and rear edges, 0.52 m above flat ground (0.37 m above the axles),
           boresight (site x) 45 deg below the horizon, site y to the camera's left. -->
      <site name="hazcam_front" pos="0.42 0 0.37" xyaxes="0.70710678 0 -0.70710678 0 1 0"
            size="0.02"/>
      <site name="hazcam_rear" pos="-0.42 0 0.37" xyaxes="-0.70710678 0 -0.70710678 0 -1 0"
            size="0.02"/>

      <body name="wheel_fl" pos="0.35 0.42 0">
        <joint name="wheel_fl" class="wheel"/>
        <geom name="wheel_fl" class="wheel"/>
      </body>
      <body name="wheel_fr" pos="0.35 -0.42 0">
        <joint name="wheel_fr" class="wheel"/>
        <geom name="wheel_fr" class="wheel"/>
      </body>
      <body name="wheel_rl" pos="-0.35 0.42 0">
        <joint name="wheel_rl" class="wheel"/>
        <geom name="wheel_rl" class="wheel"/>
      </body>
      <body name="wheel_rr" pos="-0.35 -0.42 0">
        <joint name="wheel_rr" class="wheel"/>
        <geom name="wheel_rr" class="wheel"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- ctrl: wheel speed, rad/s (+-10 rad/s = +-1.5 m/s). actrange bounds the integrated
         target angle: 1e6 rad is ~150 km of travel. -->
    <intvelocity name="wheel_fl" joint="wheel_fl" kp="300" kv="4" ctrlrange="-10 10"
                 forcerange="-10 10" actrange="-1e6 1e6"/>
    <intvelocity name="wheel_fr" joint="wheel_fr" kp="300" kv="4" ctrlrange="-10 10"
                 forcerange="-10 10" actrange="-1e6 1e6"/>
    <intvelocity name="wheel_rl" joint="wheel_rl" kp="300" kv="4" ctrlrange="-10 10"
                 forcerange="-10 10" actrange="-1e6 1e6"/>
    <intvelocity name="wheel_rr" joint="wheel_rr" kp="300" kv="4" ctrlrange="-10 10"
                 forcerange="-10 10" actrange="-1e6 1e6"/>
  </actuator>

  <sensor>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
    <jointpos name="enc_fl_pos" joint="wheel_fl"/>
    <jointpos name="enc_fr_pos" joint="wheel_fr"/>
    <jointpos name="enc_rl_pos" joint="wheel_rl"/>
    <jointpos name="enc_rr_pos" joint="wheel_rr"/>
    <jointvel name="enc_fl_vel" joint="wheel_fl"/>
    <jointvel name="enc_fr_vel" joint="wheel_fr"/>
    <jointvel name="enc_rl_vel" joint="wheel_rl"/>
    <jointvel name="enc_rr_vel" joint="wheel_rr"/>
  </sensor>
</mujoco>
