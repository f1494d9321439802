<!-- locobench quadruped: a Go1-class 12-DoF robot (12 kg, thigh = calf = 0.21 m).
     Masses sit mostly in the trunk (legs 17 % of the total) so that single-rigid-body controllers
     apply; every inertia is computed by MuJoCo from the geoms and their masses.
     Joint order (qpos, dof and actuator order): FL, FR, RL, RR x (hip_abd, hip_pitch, knee).
     Actuators are plain torque motors with the motor torque limits; the env turns each into the
     JointCommand PD law at run time. Contact: robot geoms have contype=1, conaffinity=0 (no
     self-collision); terrain geoms, added by the env, collide with them. -->
<mujoco model="locobench_quadruped">
  <compiler angle="radian" autolimits="true" inertiafromgeom="true"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <default>
    <geom contype="1" conaffinity="0" condim="3" friction="0.9 0.005 0.0001" rgba="0.55 0.57 0.62 1"/>
    <joint damping="0.1" armature="0.005"/>
    <default class="abd">
      <joint axis="1 0 0" range="-0.863 0.863"/>
      <motor forcerange="-23.7 23.7" ctrlrange="-23.7 23.7"/>
    </default>
    <default class="hip">
      <joint axis="0 1 0" range="-0.686 4.501"/>
      <motor forcerange="-23.7 23.7" ctrlrange="-23.7 23.7"/>
    </default>
    <default class="knee">
      <joint axis="0 1 0" range="-2.818 -0.888" armature="0.01"/>
      <motor forcerange="-35.55 35.55" ctrlrange="-35.55 35.55"/>
    </default>
    <default class="thigh_link">
      <geom type="capsule" fromto="0 0 0 0 0 -0.21" size="0.02" mass="0.22" rgba="0.25 0.27 0.3 1"/>
    </default>
    <default class="calf_link">
      <geom type="capsule" fromto="0 0 0 0 0 -0.19" size="0.012" mass="0.06" rgba="0.25 0.27 0.3 1"/>
    </default>
    <default class="foot">
      <geom type="sphere" pos="0 0 -0.21" size="0.02" mass="0.02" rgba="0.1 0.1 0.1 1"/>
    </default>
    <default class="hip_motor">
      <geom type="cylinder" size="0.04 0.02" quat="0.7071068 0.7071068 0 0" mass="0.2" rgba="0.2 0.2 0.22 1"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <body name="trunk" pos="0 0 0.281">
      <freejoint name="root"/>
      <camera name="track" pos="0 -1.6 0.5" xyaxes="1 0 0 0 0.3 1" mode="trackcom"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <geom name="trunk" type="box" size="0.188 0.047 0.057" mass="8.4" rgba="0.85 0.6 0.15 1"/>
      <!-- the four abduction motors, part of the trunk -->
      <geom name="FL_abd_motor" type="cylinder" pos="0.19 0.05 0" size="0.045 0.03" quat="0.7071068 0 0.7071068 0" mass="0.4"/>
      <geom name="FR_abd_motor" type="cylinder" pos="0.19 -0.05 0" size="0.045 0.03" quat="0.7071068 0 0.7071068 0" mass="0.4"/>
      <geom name="RL_abd_motor" type="cylinder" pos="-0.19 0.05 0" size="0.045 0.03" quat="0.7071068 0 0.7071068 0" mass="0.4"/>
      <geom name="RR_abd_motor" type="cylinder" pos="-0.19 -0.05 0" size="0.045 0.03" quat="0.7071068 0 0.7071068 0" mass="0.4"/>

      <body name="FL_hip" pos="0.19 0.05 0">
        <joint name="FL_hip_abd" class="abd"/>
        <geom class="hip_motor" pos="0 0.04 0"/>
        <body name="FL_thigh" pos="0 0.08 0">
          <joint name="FL_hip_pitch" class="hip"/>
          <geom class="thigh_link"/>
          <body name="FL_calf" pos="0 0 -0.21">
            <joint name="FL_knee" class="knee"/>
            <geom class="calf_link"/>
            <geom name="FL_foot" class="foot"/>
            <site name="FL_foot" pos="0 0 -0.21" size="0.005"/>
          </body>
        </body>
      </body>
      <body name="FR_hip" pos="0.19 -0.05 0">
        <joint name="FR_hip_abd" class="abd"/>
        <geom class="hip_motor" pos="0 -0.04 0"/>
        <body name="FR_thigh" pos="0 -0.08 0">
          <joint name="FR_hip_pitch" class="hip"/>
          <geom class="thigh_link"/>
          <body name="FR_calf" pos="0 0 -0.21">
            <joint name="FR_knee" class="knee"/>
            <geom class="calf_link"/>
            <geom name="FR_foot" class="foot"/>
            <site name="FR_foot" pos="0 0 -0.21" size="0.005"/>
          </body>
        </body>
      </body>
      <body name="RL_hip" pos="-0.19 0.05 0">
        <joint name="RL_hip_abd" class="abd"/>
        <geom class="hip_motor" pos="0 0.04 0"/>
        <body name="RL_thigh" pos="0 0.08 0">
          <joint name="RL_hip_pitch" class="hip"/>
          <geom class="thigh_link"/>
          <body name="RL_calf" pos="0 0 -0.21">
            <joint name="RL_knee" class="knee"/>
            <geom class="calf_link"/>
            <geom name="RL_foot" class="foot"/>
            <site name="RL_foot" pos="0 0 -0.21" size="0.005"/>
          </body>
        </body>
      </body>
      <body name="RR_hip" pos="-0.19 -0.05 0">
        <joint name="RR_hip_abd" class="abd"/>
        <geom class="hip_motor" pos="0 -0.04 0"/>
        <body name="RR_thigh" pos="0 -0.08 0">
          <joint name="RR_hip_pitch" class="hip"/>
          <geom class="thigh_link"/>
          <body name="RR_calf" pos="0 0 -0.21">
            <joint name="RR_knee" class="knee"/>
            <geom class="calf_link"/>
            <geom name="RR_foot" class="foot"/>
            <site name="RR_foot" pos="0 0 -0.21" size="0.005"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="FL_hip_abd" joint="FL_hip_abd" class="abd"/>
    <motor name="FL_hip_pitch" joint="FL_hip_pitch" class="hip"/>
    <motor name="FL_knee" joint="FL_knee" class="knee"/>
    <motor name="FR_hip_abd" joint="FR_hip_abd" class="abd"/>
    <motor name="FR_hip_pitch" joint="FR_hip_pitch" class="hip"/>
    <motor name="FR_knee" joint="FR_knee" class="knee"/>
    <motor name="RL_hip_abd" joint="RL_hip_abd" class="abd"/>
    <motor name="RL_hip_pitch" joint="RL_hip_pitch" class="hip"/>
    <motor name="RL_knee" joint="RL_knee" class="knee"/>
    <motor name="RR_hip_abd" joint="RR_hip_abd" class="abd"/>
    <motor name="RR_hip_pitch" joint="RR_hip_pitch" class="hip"/>
    <motor name="RR_knee" joint="RR_knee" class="knee"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0.281 1 0 0 0
                          0 0.9 -1.8  0 0.9 -1.8  0 0.9 -1.8  0 0.9 -1.8"/>
  </keyframe>
</mujoco>
