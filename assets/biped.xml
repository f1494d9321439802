<!-- locobench biped: a flat-footed 12-DoF humanoid lower body (35.2 kg, CoM 0.84 m at home).
     The base body "pelvis" carries the pelvis and a torso block standing in for the upper body.
     Per leg: hip yaw, roll, pitch, knee, ankle pitch, roll; thigh = shank = 0.40 m; the sole is a
     0.22 x 0.10 m box whose centre is 3 cm ahead of the ankle, with a site at the sole centre.
     Every inertia is computed by MuJoCo from the geoms and their masses.
     Joint order (qpos, dof and actuator order): L then R, each hip_yaw, hip_roll, hip_pitch, knee,
     ankle_pitch, ankle_roll. Actuators are torque motors with the motor limits; the env turns each
     into the JointCommand PD law at run time. Robot geoms: contype=1, conaffinity=0 (no
     self-collision); links that cannot reach the ground (hip and ankle housings) do not collide. -->
<mujoco model="locobench_biped">
  <compiler angle="radian" autolimits="true" inertiafromgeom="true"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <default>
    <geom contype="1" conaffinity="0" condim="3" friction="0.9 0.005 0.0001" rgba="0.55 0.57 0.62 1"/>
    <joint damping="0.5" armature="0.05"/>
    <default class="hip_yaw">
      <joint axis="0 0 1" range="-0.6 0.6"/>
      <motor forcerange="-60 60" ctrlrange="-60 60"/>
    </default>
    <default class="hip_roll">
      <joint axis="1 0 0" range="-0.5 0.5"/>
      <motor forcerange="-120 120" ctrlrange="-120 120"/>
    </default>
    <default class="hip_pitch">
      <joint axis="0 1 0" range="-1.8 0.6"/>
      <motor forcerange="-120 120" ctrlrange="-120 120"/>
    </default>
    <default class="knee">
      <joint axis="0 1 0" range="0 2.4"/>
      <motor forcerange="-150 150" ctrlrange="-150 150"/>
    </default>
    <default class="ankle_pitch">
      <joint axis="0 1 0" range="-0.9 0.7" armature="0.02"/>
      <motor forcerange="-60 60" ctrlrange="-60 60"/>
    </default>
    <default class="ankle_roll">
      <joint axis="1 0 0" range="-0.4 0.4" armature="0.02"/>
      <motor forcerange="-40 40" ctrlrange="-40 40"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 5" dir="0 0 -1" directional="true"/>
    <body name="pelvis" pos="0 0 0.9493">
      <freejoint name="root"/>
      <camera name="track" pos="0 -3.0 0.2" xyaxes="1 0 0 0 0.2 1" mode="trackcom"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <geom name="pelvis" type="box" size="0.08 0.14 0.06" mass="6.0" rgba="0.2 0.45 0.75 1"/>
      <geom name="torso" type="box" pos="0 0 0.18" size="0.10 0.15 0.13" mass="14.0" rgba="0.2 0.45 0.75 1"/>

      <body name="L_hip_yaw_link" pos="0 0.1 -0.08">
        <joint name="L_hip_yaw" class="hip_yaw"/>
        <geom type="cylinder" pos="0 0 -0.02" size="0.05 0.025" mass="1.0" contype="0"/>
        <body name="L_hip_roll_link" pos="0 0 -0.04">
          <joint name="L_hip_roll" class="hip_roll"/>
          <geom type="cylinder" size="0.05 0.04" quat="0.7071068 0 0.7071068 0" mass="1.0" contype="0"/>
          <body name="L_thigh" pos="0 0 0">
            <joint name="L_hip_pitch" class="hip_pitch"/>
            <geom name="L_thigh" type="capsule" fromto="0 0 -0.05 0 0 -0.35" size="0.05" mass="3.0"/>
            <body name="L_shank" pos="0 0 -0.40">
              <joint name="L_knee" class="knee"/>
              <geom name="L_shank" type="capsule" fromto="0 0 -0.04 0 0 -0.36" size="0.04" mass="1.6"/>
              <body name="L_ankle_link" pos="0 0 -0.40">
                <joint name="L_ankle_pitch" class="ankle_pitch"/>
                <geom type="sphere" size="0.03" mass="0.2" contype="0"/>
                <body name="L_foot" pos="0 0 0">
                  <joint name="L_ankle_roll" class="ankle_roll"/>
                  <geom name="L_foot" type="box" pos="0.03 0 -0.05" size="0.11 0.05 0.015" mass="0.8" rgba="0.1 0.1 0.1 1"/>
                  <site name="L_foot" pos="0.03 0 -0.065" size="0.01"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <body name="R_hip_yaw_link" pos="0 -0.1 -0.08">
        <joint name="R_hip_yaw" class="hip_yaw"/>
        <geom type="cylinder" pos="0 0 -0.02" size="0.05 0.025" mass="1.0" contype="0"/>
        <body name="R_hip_roll_link" pos="0 0 -0.04">
          <joint name="R_hip_roll" class="hip_roll"/>
          <geom type="cylinder" size="0.05 0.04" quat="0.7071068 0 0.7071068 0" mass="1.0" contype="0"/>
          <body name="R_thigh" pos="0 0 0">
            <joint name="R_hip_pitch" class="hip_pitch"/>
            <geom name="R_thigh" type="capsule" fromto="0 0 -0.05 0 0 -0.35" size="0.05" mass="3.0"/>
            <body name="R_shank" pos="0 0 -0.40">
              <joint name="R_knee" class="knee"/>
              <geom name="R_shank" type="capsule" fromto="0 0 -0.04 0 0 -0.36" size="0.04" mass="1.6"/>
              <body name="R_ankle_link" pos="0 0 -0.40">
                <joint name="R_ankle_pitch" class="ankle_pitch"/>
                <geom type="sphere" size="0.03" mass="0.2" contype="0"/>
                <body name="R_foot" pos="0 0 0">
                  <joint name="R_ankle_roll" class="ankle_roll"/>
                  <geom name="R_foot" type="box" pos="0.03 0 -0.05" size="0.11 0.05 0.015" mass="0.8" rgba="0.1 0.1 0.1 1"/>
                  <site name="R_foot" pos="0.03 0 -0.065" size="0.01"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="L_hip_yaw" joint="L_hip_yaw" class="hip_yaw"/>
    <motor name="L_hip_roll" joint="L_hip_roll" class="hip_roll"/>
    <motor name="L_hip_pitch" joint="L_hip_pitch" class="hip_pitch"/>
    <motor name="L_knee" joint="L_knee" class="knee"/>
    <motor name="L_ankle_pitch" joint="L_ankle_pitch" class="ankle_pitch"/>
    <motor name="L_ankle_roll" joint="L_ankle_roll" class="ankle_roll"/>
    <motor name="R_hip_yaw" joint="R_hip_yaw" class="hip_yaw"/>
    <motor name="R_hip_roll" joint="R_hip_roll" class="hip_roll"/>
    <motor name="R_hip_pitch" joint="R_hip_pitch" class="hip_pitch"/>
    <motor name="R_knee" joint="R_knee" class="knee"/>
    <motor name="R_ankle_pitch" joint="R_ankle_pitch" class="ankle_pitch"/>
    <motor name="R_ankle_roll" joint="R_ankle_roll" class="ankle_roll"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0.9493 1 0 0 0
                          0 0 -0.3 0.6 -0.3 0  0 0 -0.3 0.6 -0.3 0"/>
  </keyframe>
</mujoco>
