<!-- locobench quadruped: a Unitree Go1-class 12-DoF robot (12.7 kg, thigh = calf = 0.21 m).
     Masses and inertias are the Go1's, link by link (MuJoCo Menagerie unitree_go1/go1.xml, from
     Unitree's URDF): trunk 5.204 kg with the abduction motors, per leg hip 0.68, thigh 1.009,
     calf 0.196 kg, so the legs carry 59 % of the mass. The geoms are our own and carry no mass.
     Joint order (qpos, dof and actuator order): FL, FR, RL, RR x (hip_abd, hip_pitch, knee).
     Motors are MuJoCo dcmotors (README "Robots"): the PD law of the JointCommand runs in the
     motor's own controller, and the voltage limit gives the torque-speed envelope, full torque at
     rest falling to zero at the Go1's rated speed (30.1 / 30.1 / 20.06 rad/s), braking above it.
     Contact: robot geoms have contype 1 and conaffinity 0 (the trunk touches only the terrain); each leg's
     geoms add a bit of their own to contype and the bits of the legs listed before it to
     conaffinity (leg i: contype 1 + 2^(i+1), conaffinity the sum of 2^(j+1), j < i), so every
     two legs collide and no leg with itself; terrain geoms, added
     by the env, collide with them and carry the contact parameters (envs/terrain.py). -->
<mujoco model="locobench_quadruped">
  <compiler angle="radian" autolimits="true" inertiafromgeom="auto"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="100"/>

  <default>
    <geom contype="1" conaffinity="0" condim="3" friction="0.9 0.005 0.0001" solref="0.004 1" solimp="0.95 0.99 0.001" rgba="0.55 0.57 0.62 1"/>
    <joint damping="0.02" frictionloss="0.2" armature="0.005"/>
    <default class="abd">
      <joint axis="1 0 0" range="-0.863 0.863"/>
      <dcmotor input="pos vel ff" nominal="24 23.7 30.1" saturation="23.7 0 0" controller="0 0 0 0 0 24"/>
    </default>
    <default class="hip">
      <joint axis="0 1 0" range="-0.686 4.501"/>
      <dcmotor input="pos vel ff" nominal="24 23.7 30.1" saturation="23.7 0 0" controller="0 0 0 0 0 24"/>
    </default>
    <default class="knee">
      <joint axis="0 1 0" range="-2.818 -0.888" armature="0.01"/>
      <dcmotor input="pos vel ff" nominal="24 35.55 20.06" saturation="35.55 0 0" controller="0 0 0 0 0 24"/>
    </default>
    <default class="thigh_link">
      <geom type="capsule" fromto="0 0 0 0 0 -0.21" size="0.02" rgba="0.25 0.27 0.3 1"/>
    </default>
    <default class="calf_link">
      <geom type="capsule" fromto="0 0 0 0 0 -0.19" size="0.012" rgba="0.25 0.27 0.3 1"/>
    </default>
    <default class="foot">
      <geom type="sphere" pos="0 0 -0.21" size="0.02" rgba="0.1 0.1 0.1 1"/>
    </default>
    <default class="hip_motor">
      <geom type="cylinder" size="0.04 0.02" quat="0.7071068 0.7071068 0 0" rgba="0.2 0.2 0.22 1"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <body name="trunk" pos="0 0 0.281">
      <inertial pos="0.0223 0.002 -0.0005" quat="-0.00342088 0.705204 0.000106698 0.708996" mass="5.204" diaginertia="0.0716565 0.0630105 0.0168101"/>
      <freejoint name="root"/>
      <camera name="track" pos="0 -1.6 0.5" xyaxes="1 0 0 0 0.3 1" mode="trackcom"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <geom name="trunk" type="box" size="0.188 0.047 0.057" rgba="0.85 0.6 0.15 1"/>
      <!-- the four abduction motors, part of the trunk -->
      <geom name="FL_abd_motor" type="cylinder" pos="0.19 0.05 0" size="0.045 0.03" quat="0.7071068 0 0.7071068 0"/>
      <geom name="FR_abd_motor" type="cylinder" pos="0.19 -0.05 0" size="0.045 0.03" quat="0.7071068 0 0.7071068 0"/>
      <geom name="RL_abd_motor" type="cylinder" pos="-0.19 0.05 0" size="0.045 0.03" quat="0.7071068 0 0.7071068 0"/>
      <geom name="RR_abd_motor" type="cylinder" pos="-0.19 -0.05 0" size="0.045 0.03" quat="0.7071068 0 0.7071068 0"/>

      <body name="FL_hip" pos="0.19 0.05 0">
        <inertial pos="-0.0049166 -0.00762615 -8.865e-05" quat="0.482891 0.495027 0.514169 0.507341" mass="0.68" diaginertia="0.000734064 0.000468438 0.000398719"/>
        <joint name="FL_hip_abd" class="abd"/>
        <geom contype="3" conaffinity="0" class="hip_motor" pos="0 0.04 0"/>
        <body name="FL_thigh" pos="0 0.08 0">
          <inertial pos="-0.00304722 -0.019315 -0.0305004" quat="0.753383 0.0775126 -0.0272313 0.65243" mass="1.009" diaginertia="0.00478717 0.00460903 0.000709268"/>
          <joint name="FL_hip_pitch" class="hip"/>
          <geom contype="3" conaffinity="0" class="thigh_link"/>
          <body name="FL_calf" pos="0 0 -0.21">
            <inertial pos="0.00429862 0.000976676 -0.146197" quat="0.691246 0.00357467 0.00511118 0.722592" mass="0.195862" diaginertia="0.00149767 0.00148468 3.58427e-05"/>
            <joint name="FL_knee" class="knee"/>
            <geom contype="3" conaffinity="0" class="calf_link"/>
            <geom contype="3" conaffinity="0" name="FL_foot" class="foot"/>
            <site name="FL_foot" pos="0 0 -0.21" size="0.005"/>
          </body>
        </body>
      </body>
      <body name="FR_hip" pos="0.19 -0.05 0">
        <inertial pos="-0.0049166 0.00762615 -8.865e-05" quat="0.507341 0.514169 0.495027 0.482891" mass="0.68" diaginertia="0.000734064 0.000468438 0.000398719"/>
        <joint name="FR_hip_abd" class="abd"/>
        <geom contype="5" conaffinity="2" class="hip_motor" pos="0 -0.04 0"/>
        <body name="FR_thigh" pos="0 -0.08 0">
          <inertial pos="-0.00304722 0.019315 -0.0305004" quat="0.65243 -0.0272313 0.0775126 0.753383" mass="1.009" diaginertia="0.00478717 0.00460903 0.000709268"/>
          <joint name="FR_hip_pitch" class="hip"/>
          <geom contype="5" conaffinity="2" class="thigh_link"/>
          <body name="FR_calf" pos="0 0 -0.21">
            <inertial pos="0.00429862 0.000976676 -0.146197" quat="0.691246 0.00357467 0.00511118 0.722592" mass="0.195862" diaginertia="0.00149767 0.00148468 3.58427e-05"/>
            <joint name="FR_knee" class="knee"/>
            <geom contype="5" conaffinity="2" class="calf_link"/>
            <geom contype="5" conaffinity="2" name="FR_foot" class="foot"/>
            <site name="FR_foot" pos="0 0 -0.21" size="0.005"/>
          </body>
        </body>
      </body>
      <body name="RL_hip" pos="-0.19 0.05 0">
        <inertial pos="0.0049166 -0.00762615 -8.865e-05" quat="0.514169 0.507341 0.482891 0.495027" mass="0.68" diaginertia="0.000734064 0.000468438 0.000398719"/>
        <joint name="RL_hip_abd" class="abd"/>
        <geom contype="9" conaffinity="6" class="hip_motor" pos="0 0.04 0"/>
        <body name="RL_thigh" pos="0 0.08 0">
          <inertial pos="-0.00304722 -0.019315 -0.0305004" quat="0.753383 0.0775126 -0.0272313 0.65243" mass="1.009" diaginertia="0.00478717 0.00460903 0.000709268"/>
          <joint name="RL_hip_pitch" class="hip"/>
          <geom contype="9" conaffinity="6" class="thigh_link"/>
          <body name="RL_calf" pos="0 0 -0.21">
            <inertial pos="0.00429862 0.000976676 -0.146197" quat="0.691246 0.00357467 0.00511118 0.722592" mass="0.195862" diaginertia="0.00149767 0.00148468 3.58427e-05"/>
            <joint name="RL_knee" class="knee"/>
            <geom contype="9" conaffinity="6" class="calf_link"/>
            <geom contype="9" conaffinity="6" name="RL_foot" class="foot"/>
            <site name="RL_foot" pos="0 0 -0.21" size="0.005"/>
          </body>
        </body>
      </body>
      <body name="RR_hip" pos="-0.19 -0.05 0">
        <inertial pos="0.0049166 0.00762615 -8.865e-05" quat="0.495027 0.482891 0.507341 0.514169" mass="0.68" diaginertia="0.000734064 0.000468438 0.000398719"/>
        <joint name="RR_hip_abd" class="abd"/>
        <geom contype="17" conaffinity="14" class="hip_motor" pos="0 -0.04 0"/>
        <body name="RR_thigh" pos="0 -0.08 0">
          <inertial pos="-0.00304722 0.019315 -0.0305004" quat="0.65243 -0.0272313 0.0775126 0.753383" mass="1.009" diaginertia="0.00478717 0.00460903 0.000709268"/>
          <joint name="RR_hip_pitch" class="hip"/>
          <geom contype="17" conaffinity="14" class="thigh_link"/>
          <body name="RR_calf" pos="0 0 -0.21">
            <inertial pos="0.00429862 0.000976676 -0.146197" quat="0.691246 0.00357467 0.00511118 0.722592" mass="0.195862" diaginertia="0.00149767 0.00148468 3.58427e-05"/>
            <joint name="RR_knee" class="knee"/>
            <geom contype="17" conaffinity="14" class="calf_link"/>
            <geom contype="17" conaffinity="14" name="RR_foot" class="foot"/>
            <site name="RR_foot" pos="0 0 -0.21" size="0.005"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <dcmotor name="FL_hip_abd" joint="FL_hip_abd" class="abd"/>
    <dcmotor name="FL_hip_pitch" joint="FL_hip_pitch" class="hip"/>
    <dcmotor name="FL_knee" joint="FL_knee" class="knee"/>
    <dcmotor name="FR_hip_abd" joint="FR_hip_abd" class="abd"/>
    <dcmotor name="FR_hip_pitch" joint="FR_hip_pitch" class="hip"/>
    <dcmotor name="FR_knee" joint="FR_knee" class="knee"/>
    <dcmotor name="RL_hip_abd" joint="RL_hip_abd" class="abd"/>
    <dcmotor name="RL_hip_pitch" joint="RL_hip_pitch" class="hip"/>
    <dcmotor name="RL_knee" joint="RL_knee" class="knee"/>
    <dcmotor name="RR_hip_abd" joint="RR_hip_abd" class="abd"/>
    <dcmotor name="RR_hip_pitch" joint="RR_hip_pitch" class="hip"/>
    <dcmotor name="RR_knee" joint="RR_knee" class="knee"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0.281 1 0 0 0
                          0 0.9 -1.8  0 0.9 -1.8  0 0.9 -1.8  0 0.9 -1.8"/>
  </keyframe>
</mujoco>
