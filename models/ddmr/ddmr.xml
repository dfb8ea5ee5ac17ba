<!--
  Differential-drive mobile robot of Bosera et al., "Finite Time Trajectory Tracking of a Mobile
  Robot Using Cascaded Terminal Sliding Mode Control Under the Presence of Random Gaussian
  Disturbance", Table 1. Two driven wheels on one axle and a frictionless castor in front.

  The base frame origin is the axle midpoint P (the reference point of the pose (x, y, theta),
  Fig. 1), at wheel-radius height; +x points forward, +z up, so the right wheel is at -y.
  Every number's source is in models/README.md.
-->
<mujoco model="ddmr">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <default>
    <default class="ddmr">
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2"/>
      </default>
      <default class="collision">
        <geom group="3"/>
        <!-- A sphere of the wheel radius touches the floor in one point straight below the axle,
             as the paper's rolling constraint assumes; a cylinder's line contact scrubs in turns
             (measured in experiments/validate). -->
        <default class="wheel_collision">
          <geom type="sphere" size="0.05" condim="3" priority="1" friction="1 0.005 0.0001"
                solref="-200000 -1000" solimp="0.95 0.99 0.001"/>
        </default>
        <!-- The analytic model has no castor: it may carry load but must transmit no friction. -->
        <default class="castor_collision">
          <geom type="sphere" size="0.025" condim="1" priority="1" friction="0 0 0"
                solref="-200000 -1000" solimp="0.95 0.99 0.001"/>
        </default>
      </default>
      <default class="wheel">
        <joint type="hinge" axis="0 1 0" damping="0" armature="0" frictionloss="0"/>
        <motor ctrlrange="-2000 2000" gear="1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" pos="0 0 0.05" childclass="ddmr">
      <freejoint name="base"/>
      <!-- Table 1: m_c = 6 kg at a = 0.1 m ahead of P; I_c = 3 kg m^2 about the vertical axis through
           the COM. Roll and pitch inertia are not in Table 1: those of a uniform square slab with
           I_zz = 3 kg m^2 and 0.1 m thickness (models/README.md). -->
      <inertial mass="6" pos="0.1 0 0" diaginertia="1.505 1.505 3"/>
      <geom name="chassis" class="visual" type="box" size="0.35 0.42 0.03" pos="0.1 0 0.05"
            rgba="0.25 0.35 0.55 1"/>
      <geom name="castor_strut" class="visual" type="cylinder" size="0.008 0.02" pos="0.4 0 0.0"
            rgba="0.3 0.3 0.3 1"/>
      <geom name="castor" class="castor_collision" pos="0.4 0 -0.025"/>
      <geom name="castor_visual" class="visual" type="sphere" size="0.025" pos="0.4 0 -0.025"
            rgba="0.2 0.2 0.2 1"/>
      <site name="P" pos="0 0 0" size="0.01" rgba="1 0.2 0.2 1"/>

      <body name="right_wheel" pos="0 -0.5 0">
        <!-- Table 1: m_w = 0.5 kg, I_w = 0.01875 kg m^2 about the axle, I_m = 0.5 kg m^2 about a
             diameter (wheel with its motor). -->
        <inertial mass="0.5" pos="0 0 0" diaginertia="0.5 0.01875 0.5"/>
        <joint name="right_wheel" class="wheel"/>
        <geom name="right_wheel" class="wheel_collision"/>
        <geom name="right_wheel_visual" class="visual" type="cylinder" size="0.05 0.015"
              euler="1.5707963 0 0" rgba="0.1 0.1 0.1 1"/>
        <geom name="right_wheel_spoke" class="visual" type="box" size="0.04 0.017 0.006"
              rgba="0.9 0.7 0.1 1"/>
      </body>
      <body name="left_wheel" pos="0 0.5 0">
        <inertial mass="0.5" pos="0 0 0" diaginertia="0.5 0.01875 0.5"/>
        <joint name="left_wheel" class="wheel"/>
        <geom name="left_wheel" class="wheel_collision"/>
        <geom name="left_wheel_visual" class="visual" type="cylinder" size="0.05 0.015"
              euler="1.5707963 0 0" rgba="0.1 0.1 0.1 1"/>
        <geom name="left_wheel_spoke" class="visual" type="box" size="0.04 0.017 0.006"
              rgba="0.9 0.7 0.1 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Wheel torque [N m] at the wheel; positive on both drives the robot forward. -->
    <motor name="right_wheel" joint="right_wheel" class="wheel"/>
    <motor name="left_wheel" joint="left_wheel" class="wheel"/>
  </actuator>

  <sensor>
    <jointvel name="right_wheel_speed" joint="right_wheel"/>
    <jointvel name="left_wheel_speed" joint="left_wheel"/>
    <framepos name="P_pos" objtype="site" objname="P"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0.05 1 0 0 0 0 0"/>
  </keyframe>
</mujoco>
