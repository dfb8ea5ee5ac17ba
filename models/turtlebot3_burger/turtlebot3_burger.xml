<!--
  TurtleBot3 Burger-class differential drive. Masses, inertias and geometry from ROBOTIS's public
  URDF (turtlebot3_description/urdf/turtlebot3_burger.urdf); see README.md for each number.

  Joint names are the URDF's (wheel_right_joint, wheel_left_joint), so the project needs
  `--wheels wheel_right_joint,wheel_left_joint`. The wheels are driven by velocity servos, as the
  Dynamixel XL430 runs in velocity mode; ddmr_mj.mj.adapter replaces them with torque motors.
-->
<mujoco model="turtlebot3_burger">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <default>
    <default class="burger">
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2"/>
      </default>
      <default class="collision">
        <geom group="3" solref="-200000 -1000" solimp="0.95 0.99 0.001"/>
        <!-- The URDF's 18 mm-wide cylinder tyre. -->
        <default class="tyre">
          <geom type="cylinder" size="0.033 0.009" euler="1.5707963 0 0" condim="3" priority="1" friction="1 0.005 0.0001"/>
        </default>
        <!-- Ball castor: the ball rolls in its socket, so it carries load without friction. -->
        <default class="ball_castor">
          <geom type="sphere" size="0.005" condim="1" priority="1" friction="0 0 0"/>
        </default>
      </default>
      <default class="wheel">
        <joint type="hinge" axis="0 1 0"/>
        <velocity kv="0.5" ctrlrange="-6.67 6.67"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- base_link: 10 mm above the floor (base_footprint); the axle is 23 mm above it. -->
    <body name="base_link" pos="0 0 0.010" childclass="burger">
      <freejoint name="base_link"/>
      <inertial mass="0.82573504" pos="0 0 0"
                fullinertia="2.2124416e-03 2.1193702e-03 2.0064271e-03 -1.2294101e-05 3.4938785e-05 -5.0120904e-06"/>
      <geom name="plate" class="visual" type="box" size="0.07 0.07 0.0715" pos="-0.032 0 0.0715"
            rgba="0.3 0.3 0.3 1"/>
      <body name="base_scan" pos="-0.032 0 0.172">
        <!-- LDS-01 lidar; the URDF's inertia (1e-3 kg m^2) is a placeholder, kept as published. -->
        <inertial mass="0.114" pos="0 0 0" diaginertia="0.001 0.001 0.001"/>
        <geom name="lidar" class="visual" type="cylinder" size="0.035 0.0158" pos="0.015 0 -0.0065"
              rgba="0.15 0.15 0.15 1"/>
      </body>
      <body name="caster_back_link" pos="-0.081 0 -0.004">
        <inertial mass="0.005" pos="0 0 0" diaginertia="0.001 0.001 0.001"/>
        <geom name="caster_back" class="ball_castor" pos="0 0 -0.001"/>
      </body>
      <body name="wheel_right_link" pos="0 -0.080 0.023">
        <!-- URDF inertia with its axle axis (link z) turned onto y. -->
        <inertial mass="2.8498940e-02" pos="0 0 0" diaginertia="1.1175580e-05 2.0712558e-05 1.1192413e-05"/>
        <joint name="wheel_right_joint" class="wheel"/>
        <geom name="wheel_right" class="tyre"/>
        <geom name="wheel_right_visual" class="visual" type="cylinder" size="0.033 0.009"
              euler="1.5707963 0 0" rgba="0.1 0.1 0.1 1"/>
        <geom name="wheel_right_mark" class="visual" type="box" size="0.025 0.0095 0.004" rgba="0.9 0.6 0.1 1"/>
      </body>
      <body name="wheel_left_link" pos="0 0.080 0.023">
        <inertial mass="2.8498940e-02" pos="0 0 0" diaginertia="1.1175580e-05 2.0712558e-05 1.1192413e-05"/>
        <joint name="wheel_left_joint" class="wheel"/>
        <geom name="wheel_left" class="tyre"/>
        <geom name="wheel_left_visual" class="visual" type="cylinder" size="0.033 0.009"
              euler="1.5707963 0 0" rgba="0.1 0.1 0.1 1"/>
        <geom name="wheel_left_mark" class="visual" type="box" size="0.025 0.0095 0.004" rgba="0.9 0.6 0.1 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Wheel speed servos [rad/s]; 6.67 rad/s is the Burger's 0.22 m/s. -->
    <velocity name="wheel_right_velocity" joint="wheel_right_joint" class="wheel"/>
    <velocity name="wheel_left_velocity" joint="wheel_left_joint" class="wheel"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0.010 1 0 0 0 0 0"/>
  </keyframe>
</mujoco>
