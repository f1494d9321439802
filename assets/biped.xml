<!-- locobench biped: a Unitree G1-class 12-DoF humanoid lower body (33.3 kg).
     Reference: Unitree G1 (MuJoCo Menagerie unitree_g1/g1.xml, rev 1.0). Link by link its masses
     are the G1's: pelvis 3.813 kg; an upper-body block of 15.156 kg standing in for the G1's waist,
     torso and arms (rigid here); per leg 1.35 / 1.52 / 1.702 / 1.932 / 0.074 / 0.608 kg from the
     hip down (7.19 kg). Thigh 0.337 m, shank 0.300 m, ankle to sole 0.053 m as the G1's; the sole
     is a 0.17 x 0.06 m box (the G1's contact span) whose centre is 3.5 cm ahead of the ankle, with a
     site at the sole centre. Per leg: hip yaw, roll, pitch, knee, ankle pitch, roll. Each link's
     inertial has the G1 link's mass, principal moments and axes (ours is a yaw-roll-pitch chain at
     one point, the G1's pitch-roll-yaw with offsets: each of our links takes the G1 link of the same
     mass, at our link's centre); the pelvis and the upper body are the G1's (the upper body's at the
     G1's stand keyframe); joint ranges are the G1's. The geoms carry no mass.
     Joint order (qpos, dof and actuator order): L then R, each hip_yaw, hip_roll, hip_pitch, knee,
     ankle_pitch, ankle_roll. Motors are MuJoCo dcmotors with the G1's torque limits and rated
     speeds (88 / 139 / 88 / 139 / 50 / 50 N m; 32 / 20 / 32 / 20 / 37 / 37 rad/s) and armature;
     the PD law of the JointCommand runs in the motor's controller (envs/motors.py). Robot geoms:
     contype 1 and conaffinity 0 (the trunk touches only the terrain); each leg's
     geoms add a bit of their own to contype and the bits of the legs listed before it to
     conaffinity (leg i: contype 1 + 2^(i+1), conaffinity the sum of 2^(j+1), j < i), so every
     two legs collide and no leg with itself (thighs, shanks and soles: a leg cannot pass through the
     other); links that cannot reach the ground (hip and ankle housings) do not collide. The geoms'
     own solref and solimp act only where two legs touch (against the terrain, the terrain's win by
     priority): the stiffest time constant the 2 ms step allows and an impedance of 0.99-0.999 over
     0.5 mm, hard shells meeting, so a leg pressed into the other yields no more than a fraction of a
     millimetre. -->
<mujoco model="locobench_biped">
  <compiler angle="radian" autolimits="true" inertiafromgeom="auto"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="100"/>

  <default>
    <geom contype="1" conaffinity="0" condim="3" friction="0.9 0.005 0.0001" solref="0.004 1" solimp="0.99 0.999 0.0005" rgba="0.55 0.57 0.62 1"/>
    <joint damping="0.02" frictionloss="0.3"/>
    <default class="hip_yaw">
      <joint axis="0 0 1" range="-2.7576 2.7576" armature="0.0102"/>
      <dcmotor input="pos vel ff" nominal="48 88 32" saturation="88 0 0" controller="0 0 0 0 0 48"/>
    </default>
    <default class="hip_roll">
      <joint axis="1 0 0" armature="0.0251"/>
      <dcmotor input="pos vel ff" nominal="48 139 20" saturation="139 0 0" controller="0 0 0 0 0 48"/>
    </default>
    <default class="hip_pitch">
      <joint axis="0 1 0" range="-2.5307 2.8798" armature="0.0102"/>
      <dcmotor input="pos vel ff" nominal="48 88 32" saturation="88 0 0" controller="0 0 0 0 0 48"/>
    </default>
    <default class="knee">
      <joint axis="0 1 0" range="-0.087267 2.8798" armature="0.0251"/>
      <dcmotor input="pos vel ff" nominal="48 139 20" saturation="139 0 0" controller="0 0 0 0 0 48"/>
    </default>
    <default class="ankle_pitch">
      <joint axis="0 1 0" range="-0.87267 0.5236" armature="0.0072"/>
      <dcmotor input="pos vel ff" nominal="48 50 37" saturation="50 0 0" controller="0 0 0 0 0 48"/>
    </default>
    <default class="ankle_roll">
      <joint axis="1 0 0" range="-0.2618 0.2618" armature="0.0072"/>
      <dcmotor input="pos vel ff" nominal="48 50 37" saturation="50 0 0" controller="0 0 0 0 0 48"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 5" dir="0 0 -1" directional="true"/>
    <body name="pelvis" pos="0 0 0.7915">
      <inertial pos="0 0 -0.07605" quat="1 0 -0.000399148 0" mass="3.813" diaginertia="0.010549 0.0093089 0.0079184"/>
      <freejoint name="root"/>
      <camera name="track" pos="0 -3.0 0.2" xyaxes="1 0 0 0 0.2 1" mode="trackcom"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <geom name="pelvis" type="box" size="0.07 0.13 0.05" rgba="0.2 0.45 0.75 1"/>
      <body name="upper_body" pos="0 0 0.2">
        <!-- the G1's waist, torso and arms as one body, at its stand keyframe (arms down, elbows bent) -->
        <inertial pos="-0.0092 0.0002 -0.0269" mass="15.156" fullinertia="0.544196 0.298233 0.269118 1.42e-05 -0.013965 -0.000153"/>
        <geom name="torso" type="box" size="0.09 0.15 0.15" rgba="0.2 0.45 0.75 1"/>
      </body>

      <body name="L_hip_yaw_link" pos="0 0.118 -0.09">
        <inertial pos="0 0 -0.02" quat="0.954862 0.293964 0.0302556 0.030122" mass="1.35" diaginertia="0.00181517 0.00153422 0.00116212"/>
        <joint name="L_hip_yaw" class="hip_yaw"/>
        <geom type="cylinder" pos="0 0 -0.02" size="0.05 0.025" contype="0"/>
        <body name="L_hip_roll_link" pos="0 0 -0.04">
          <inertial pos="0 0 0" quat="0.977808 -1.97119e-05 0.205576 -0.0403793" mass="1.52" diaginertia="0.00254986 0.00241169 0.00148755"/>
          <joint name="L_hip_roll" class="hip_roll" range="-0.5236 2.9671"/>
          <geom type="cylinder" size="0.05 0.04" quat="0.7071068 0 0.7071068 0" contype="0"/>
          <body name="L_thigh" pos="0 0 0">
            <inertial pos="0 0 -0.17" quat="0.600598 0.15832 0.223482 0.751181" mass="1.702" diaginertia="0.00776166 0.00717575 0.00160139"/>
            <joint name="L_hip_pitch" class="hip_pitch"/>
            <geom contype="3" conaffinity="0" name="L_thigh" type="capsule" fromto="0 0 -0.05 0 0 -0.29" size="0.05"/>
            <body name="L_shank" pos="0 0 -0.337">
              <inertial pos="0 0 -0.15" quat="0.923418 -0.0327699 0.0158246 0.382067" mass="1.932" diaginertia="0.0113804 0.0112778 0.00146458"/>
              <joint name="L_knee" class="knee"/>
              <geom contype="3" conaffinity="0" name="L_shank" type="capsule" fromto="0 0 -0.04 0 0 -0.26" size="0.04"/>
              <body name="L_ankle_link" pos="0 0 -0.30">
                <inertial pos="0 0 0" quat="0.603053 0.369225 0.369225 0.603053" mass="0.074" diaginertia="1.89e-05 1.40805e-05 6.9195e-06"/>
                <joint name="L_ankle_pitch" class="ankle_pitch"/>
                <geom type="sphere" size="0.02" contype="0"/>
                <body name="L_foot" pos="0 0 0">
                  <inertial pos="0.035 0 -0.043" quat="-0.000481092 0.728482 -0.000618967 0.685065" mass="0.608" diaginertia="0.00167218 0.0016161 0.000217621"/>
                  <joint name="L_ankle_roll" class="ankle_roll"/>
                  <geom contype="3" conaffinity="0" name="L_foot" type="box" pos="0.035 0 -0.043" size="0.085 0.03 0.01" rgba="0.1 0.1 0.1 1"/>
                  <site name="L_foot" pos="0.035 0 -0.053" size="0.01"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <body name="R_hip_yaw_link" pos="0 -0.118 -0.09">
        <inertial pos="0 0 -0.02" quat="0.954862 -0.293964 0.0302556 -0.030122" mass="1.35" diaginertia="0.00181517 0.00153422 0.00116212"/>
        <joint name="R_hip_yaw" class="hip_yaw"/>
        <geom type="cylinder" pos="0 0 -0.02" size="0.05 0.025" contype="0"/>
        <body name="R_hip_roll_link" pos="0 0 -0.04">
          <inertial pos="0 0 0" quat="0.977808 1.97119e-05 0.205576 0.0403793" mass="1.52" diaginertia="0.00254986 0.00241169 0.00148755"/>
          <joint name="R_hip_roll" class="hip_roll" range="-2.9671 0.5236"/>
          <geom type="cylinder" size="0.05 0.04" quat="0.7071068 0 0.7071068 0" contype="0"/>
          <body name="R_thigh" pos="0 0 0">
            <inertial pos="0 0 -0.17" quat="0.751181 0.223482 0.15832 0.600598" mass="1.702" diaginertia="0.00776166 0.00717575 0.00160139"/>
            <joint name="R_hip_pitch" class="hip_pitch"/>
            <geom contype="5" conaffinity="2" name="R_thigh" type="capsule" fromto="0 0 -0.05 0 0 -0.29" size="0.05"/>
            <body name="R_shank" pos="0 0 -0.337">
              <inertial pos="0 0 -0.15" quat="0.923439 0.0345276 0.0116333 -0.382012" mass="1.932" diaginertia="0.0113804 0.0112778 0.00146458"/>
              <joint name="R_knee" class="knee"/>
              <geom contype="5" conaffinity="2" name="R_shank" type="capsule" fromto="0 0 -0.04 0 0 -0.26" size="0.04"/>
              <body name="R_ankle_link" pos="0 0 -0.30">
                <inertial pos="0 0 0" quat="0.603053 0.369225 0.369225 0.603053" mass="0.074" diaginertia="1.89e-05 1.40805e-05 6.9195e-06"/>
                <joint name="R_ankle_pitch" class="ankle_pitch"/>
                <geom type="sphere" size="0.02" contype="0"/>
                <body name="R_foot" pos="0 0 0">
                  <inertial pos="0.035 0 -0.043" quat="0.000481092 0.728482 0.000618967 0.685065" mass="0.608" diaginertia="0.00167218 0.0016161 0.000217621"/>
                  <joint name="R_ankle_roll" class="ankle_roll"/>
                  <geom contype="5" conaffinity="2" name="R_foot" type="box" pos="0.035 0 -0.043" size="0.085 0.03 0.01" rgba="0.1 0.1 0.1 1"/>
                  <site name="R_foot" pos="0.035 0 -0.053" size="0.01"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <dcmotor name="L_hip_yaw" joint="L_hip_yaw" class="hip_yaw"/>
    <dcmotor name="L_hip_roll" joint="L_hip_roll" class="hip_roll"/>
    <dcmotor name="L_hip_pitch" joint="L_hip_pitch" class="hip_pitch"/>
    <dcmotor name="L_knee" joint="L_knee" class="knee"/>
    <dcmotor name="L_ankle_pitch" joint="L_ankle_pitch" class="ankle_pitch"/>
    <dcmotor name="L_ankle_roll" joint="L_ankle_roll" class="ankle_roll"/>
    <dcmotor name="R_hip_yaw" joint="R_hip_yaw" class="hip_yaw"/>
    <dcmotor name="R_hip_roll" joint="R_hip_roll" class="hip_roll"/>
    <dcmotor name="R_hip_pitch" joint="R_hip_pitch" class="hip_pitch"/>
    <dcmotor name="R_knee" joint="R_knee" class="knee"/>
    <dcmotor name="R_ankle_pitch" joint="R_ankle_pitch" class="ankle_pitch"/>
    <dcmotor name="R_ankle_roll" joint="R_ankle_roll" class="ankle_roll"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0.7915 1 0 0 0
                          0 0 -0.3 0.6 -0.3 0  0 0 -0.3 0.6 -0.3 0"/>
  </keyframe>
</mujoco>
