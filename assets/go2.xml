<!-- locobench go2: a Unitree Go2 (15.2 kg, thigh = calf = 0.213 m).
     Masses, inertias, link offsets and joint ranges are the Go2's, link by link (MuJoCo Menagerie
     unitree_go2/go2.xml): trunk 6.921 kg, per leg hip 0.678, thigh 1.152, calf 0.241 kg, so the
     legs carry 54 % of the mass. The collision geoms are Menagerie's primitives; its visual
     meshes are left out, and the geoms carry no mass.
     Joint order (qpos, dof and actuator order): FL, FR, RL, RR x (hip_abd, hip_pitch, knee).
     Motors are MuJoCo dcmotors, each set whole in one class with no dcmotor above it (a dcmotor
     default under a parent class that has one compiles to another motor): 23.7 N m at rest
     falling to zero at 30.1 rad/s at the hips, 45.43 N m falling to zero at 15.7 rad/s at the
     knee (Menagerie's ctrlrange; Unitree's Go2 joint velocity limits).
     Contact as for the other robots: robot geoms have priority 0 and the benchmark's friction,
     contype 1 and conaffinity 0 (the trunk touches only the terrain); each leg's
     geoms add a bit of their own to contype and the bits of the legs listed before it to
     conaffinity (leg i: contype 1 + 2^(i+1), conaffinity the sum of 2^(j+1), j < i), so every
     two legs collide and no leg with itself; the terrain, added by the env, carries the contact parameters.
     Menagerie's foot class (priority 1, friction 0.8, condim 6, its own solimp) would replace
     the scenario's ground friction and is not used. The `home` keyframe stands the feet on z = 0
     (Menagerie's base height of 0.27 m puts them 1.7 cm into the floor). -->
<mujoco model="locobench_go2">
  <compiler angle="radian" autolimits="true" inertiafromgeom="auto"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="100"/>

  <default>
    <geom contype="1" conaffinity="0" condim="3" friction="0.9 0.005 0.0001" solref="0.004 1" solimp="0.95 0.99 0.001" rgba="0.55 0.57 0.62 1"/>
    <joint damping="0.02" frictionloss="0.2" armature="0.01"/>
    <default class="abd">
      <joint axis="1 0 0" range="-1.0472 1.0472"/>
      <dcmotor input="pos vel ff" nominal="24 23.7 30.1" saturation="23.7 0 0" controller="0 0 0 0 0 24"/>
    </default>
    <default class="front_hip">
      <joint axis="0 1 0" range="-1.5708 3.4907"/>
    </default>
    <default class="rear_hip">
      <joint axis="0 1 0" range="-0.5236 4.5379"/>
    </default>
    <default class="hip_pitch_motor">
      <dcmotor input="pos vel ff" nominal="24 23.7 30.1" saturation="23.7 0 0" controller="0 0 0 0 0 24"/>
    </default>
    <default class="knee">
      <joint axis="0 1 0" range="-2.7227 -0.83776"/>
      <dcmotor input="pos vel ff" nominal="24 45.43 15.7" saturation="45.43 0 0" controller="0 0 0 0 0 24"/>
    </default>
    <default class="thigh_link">
      <geom type="box" size="0.1065 0.01225 0.017" pos="0 0 -0.1065" quat="0.707107 0 0.707107 0" rgba="0.25 0.27 0.3 1"/>
    </default>
    <default class="calf_upper">
      <geom type="cylinder" size="0.013 0.06" pos="0.01 0 -0.06" quat="0.995004 0 -0.0998334 0" rgba="0.25 0.27 0.3 1"/>
    </default>
    <default class="calf_lower">
      <geom type="cylinder" size="0.011 0.0325" pos="0.02 0 -0.148" quat="0.999688 0 0.0249974 0" rgba="0.25 0.27 0.3 1"/>
    </default>
    <default class="foot">
      <geom type="sphere" pos="-0.002 0 -0.213" size="0.022" rgba="0.1 0.1 0.1 1"/>
    </default>
    <default class="hip_motor">
      <geom type="cylinder" size="0.046 0.02" quat="0.7071068 0.7071068 0 0" rgba="0.2 0.2 0.22 1"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <body name="trunk" pos="0 0 0.2884">
      <inertial pos="0.021112 0 -0.005366" quat="-0.000543471 0.713435 -0.00173769 0.700719" mass="6.921" diaginertia="0.107027 0.0980771 0.0244531"/>
      <freejoint name="root"/>
      <camera name="track" pos="0 -1.6 0.5" xyaxes="1 0 0 0 0.3 1" mode="trackcom"/>
      <site name="imu" pos="-0.02557 0 0.04232" size="0.01"/>
      <geom name="trunk" type="box" size="0.1881 0.04675 0.057" rgba="0.85 0.85 0.88 1"/>
      <geom name="head_upper" type="cylinder" size="0.05 0.045" pos="0.285 0 0.01"/>
      <geom name="head_lower" type="sphere" size="0.047" pos="0.293 0 -0.06"/>

      <body name="FL_hip" pos="0.1934 0.0465 0">
        <inertial pos="-0.0054 0.00194 -0.000105" quat="0.497014 0.499245 0.505462 0.498237" mass="0.678" diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint name="FL_hip_abd" class="abd"/>
        <geom contype="3" conaffinity="0" class="hip_motor" pos="0 0.08 0"/>
        <body name="FL_thigh" pos="0 0.0955 0">
          <inertial pos="-0.00374 -0.0223 -0.0327" quat="0.829533 0.0847635 -0.0200632 0.551623" mass="1.152" diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint name="FL_hip_pitch" class="front_hip"/>
          <geom contype="3" conaffinity="0" class="thigh_link"/>
          <body name="FL_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 -0.000622121 -0.141417" quat="0.710672 0.00154099 -0.00450087 0.703508" mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint name="FL_knee" class="knee"/>
            <geom contype="3" conaffinity="0" class="calf_upper"/>
            <geom contype="3" conaffinity="0" class="calf_lower"/>
            <geom contype="3" conaffinity="0" name="FL_foot" class="foot"/>
            <site name="FL_foot" pos="-0.002 0 -0.213" size="0.005"/>
          </body>
        </body>
      </body>
      <body name="FR_hip" pos="0.1934 -0.0465 0">
        <inertial pos="-0.0054 -0.00194 -0.000105" quat="0.498237 0.505462 0.499245 0.497014" mass="0.678" diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint name="FR_hip_abd" class="abd"/>
        <geom contype="5" conaffinity="2" class="hip_motor" pos="0 -0.08 0"/>
        <body name="FR_thigh" pos="0 -0.0955 0">
          <inertial pos="-0.00374 0.0223 -0.0327" quat="0.551623 -0.0200632 0.0847635 0.829533" mass="1.152" diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint name="FR_hip_pitch" class="front_hip"/>
          <geom contype="5" conaffinity="2" class="thigh_link"/>
          <body name="FR_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 0.000622121 -0.141417" quat="0.703508 -0.00450087 0.00154099 0.710672" mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint name="FR_knee" class="knee"/>
            <geom contype="5" conaffinity="2" class="calf_upper"/>
            <geom contype="5" conaffinity="2" class="calf_lower"/>
            <geom contype="5" conaffinity="2" name="FR_foot" class="foot"/>
            <site name="FR_foot" pos="-0.002 0 -0.213" size="0.005"/>
          </body>
        </body>
      </body>
      <body name="RL_hip" pos="-0.1934 0.0465 0">
        <inertial pos="0.0054 0.00194 -0.000105" quat="0.505462 0.498237 0.497014 0.499245" mass="0.678" diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint name="RL_hip_abd" class="abd"/>
        <geom contype="9" conaffinity="6" class="hip_motor" pos="0 0.08 0"/>
        <body name="RL_thigh" pos="0 0.0955 0">
          <inertial pos="-0.00374 -0.0223 -0.0327" quat="0.829533 0.0847635 -0.0200632 0.551623" mass="1.152" diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint name="RL_hip_pitch" class="rear_hip"/>
          <geom contype="9" conaffinity="6" class="thigh_link"/>
          <body name="RL_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 -0.000622121 -0.141417" quat="0.710672 0.00154099 -0.00450087 0.703508" mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint name="RL_knee" class="knee"/>
            <geom contype="9" conaffinity="6" class="calf_upper"/>
            <geom contype="9" conaffinity="6" class="calf_lower"/>
            <geom contype="9" conaffinity="6" name="RL_foot" class="foot"/>
            <site name="RL_foot" pos="-0.002 0 -0.213" size="0.005"/>
          </body>
        </body>
      </body>
      <body name="RR_hip" pos="-0.1934 -0.0465 0">
        <inertial pos="0.0054 -0.00194 -0.000105" quat="0.499245 0.497014 0.498237 0.505462" mass="0.678" diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint name="RR_hip_abd" class="abd"/>
        <geom contype="17" conaffinity="14" class="hip_motor" pos="0 -0.08 0"/>
        <body name="RR_thigh" pos="0 -0.0955 0">
          <inertial pos="-0.00374 0.0223 -0.0327" quat="0.551623 -0.0200632 0.0847635 0.829533" mass="1.152" diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint name="RR_hip_pitch" class="rear_hip"/>
          <geom contype="17" conaffinity="14" class="thigh_link"/>
          <body name="RR_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 0.000622121 -0.141417" quat="0.703508 -0.00450087 0.00154099 0.710672" mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint name="RR_knee" class="knee"/>
            <geom contype="17" conaffinity="14" class="calf_upper"/>
            <geom contype="17" conaffinity="14" class="calf_lower"/>
            <geom contype="17" conaffinity="14" name="RR_foot" class="foot"/>
            <site name="RR_foot" pos="-0.002 0 -0.213" size="0.005"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <dcmotor name="FL_hip_abd" joint="FL_hip_abd" class="abd"/>
    <dcmotor name="FL_hip_pitch" joint="FL_hip_pitch" class="hip_pitch_motor"/>
    <dcmotor name="FL_knee" joint="FL_knee" class="knee"/>
    <dcmotor name="FR_hip_abd" joint="FR_hip_abd" class="abd"/>
    <dcmotor name="FR_hip_pitch" joint="FR_hip_pitch" class="hip_pitch_motor"/>
    <dcmotor name="FR_knee" joint="FR_knee" class="knee"/>
    <dcmotor name="RL_hip_abd" joint="RL_hip_abd" class="abd"/>
    <dcmotor name="RL_hip_pitch" joint="RL_hip_pitch" class="hip_pitch_motor"/>
    <dcmotor name="RL_knee" joint="RL_knee" class="knee"/>
    <dcmotor name="RR_hip_abd" joint="RR_hip_abd" class="abd"/>
    <dcmotor name="RR_hip_pitch" joint="RR_hip_pitch" class="hip_pitch_motor"/>
    <dcmotor name="RR_knee" joint="RR_knee" class="knee"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0.2884 1 0 0 0
                          0 0.9 -1.8  0 0.9 -1.8  0 0.9 -1.8  0 0.9 -1.8"/>
  </keyframe>
</mujoco>
