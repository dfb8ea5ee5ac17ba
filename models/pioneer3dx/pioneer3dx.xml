<!--
  Pioneer 3-DX-class research platform: two front drive wheels, a swivel castor behind, so the
  centre of mass lies behind the axle (a < 0). Numbers from the Pioneer 3 Operations Manual
  (MobileRobots/Adept, public) where it gives them, estimates otherwise: README.md.
  Follows the project's default names, so it needs no flags.
-->
<mujoco model="pioneer3dx">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <default>
    <default class="p3dx">
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2"/>
      </default>
      <default class="collision">
        <geom group="3" solref="-200000 -1000" solimp="0.95 0.99 0.001"/>
        <!-- Crowned pneumatic tyre: touches the floor near its centre line; modelled as a point
             contact (sphere of the wheel radius). -->
        <default class="tyre">
          <geom type="sphere" size="0.0975" condim="3" priority="1" friction="1 0.005 0.0001"/>
        </default>
        <!-- Swivel castor: it turns to follow the motion, so it carries load without side force. -->
        <default class="castor">
          <geom type="sphere" size="0.0375" condim="1" priority="1" friction="0 0 0"/>
        </default>
      </default>
      <default class="wheel">
        <!-- armature: motor rotor inertia seen at the wheel through the 38.3:1 gearhead (estimate). -->
        <joint type="hinge" axis="0 1 0" armature="0.0015"/>
        <motor ctrlrange="-20 20" gear="1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" pos="0 0 0.0975" childclass="p3dx">
      <freejoint name="base"/>
      <!-- 8 kg without the drive wheels (9 kg robot); COM 45 mm behind the axle and 50 mm above it;
           inertia of a uniform 0.44 x 0.27 x 0.20 m box (estimates). -->
      <inertial mass="8.0" pos="-0.045 0 0.05" diaginertia="0.075 0.156 0.178"/>
      <geom name="body" class="visual" type="box" size="0.2275 0.135 0.09" pos="-0.045 0 0.06"
            rgba="0.75 0.1 0.1 1"/>
      <geom name="castor" class="castor" pos="-0.20 0 -0.06"/>
      <geom name="castor_visual" class="visual" type="sphere" size="0.0375" pos="-0.20 0 -0.06"
            rgba="0.2 0.2 0.2 1"/>
      <body name="right_wheel" pos="0 -0.1655 0">
        <inertial mass="0.5" pos="0 0 0" diaginertia="0.00128 0.00238 0.00128"/>
        <joint name="right_wheel" class="wheel"/>
        <geom name="right_wheel" class="tyre"/>
        <geom name="right_wheel_visual" class="visual" type="cylinder" size="0.0975 0.02375"
              euler="1.5707963 0 0" rgba="0.1 0.1 0.1 1"/>
        <geom name="right_wheel_hub" class="visual" type="box" size="0.07 0.025 0.012" rgba="0.9 0.7 0.1 1"/>
      </body>
      <body name="left_wheel" pos="0 0.1655 0">
        <inertial mass="0.5" pos="0 0 0" diaginertia="0.00128 0.00238 0.00128"/>
        <joint name="left_wheel" class="wheel"/>
        <geom name="left_wheel" class="tyre"/>
        <geom name="left_wheel_visual" class="visual" type="cylinder" size="0.0975 0.02375"
              euler="1.5707963 0 0" rgba="0.1 0.1 0.1 1"/>
        <geom name="left_wheel_hub" class="visual" type="box" size="0.07 0.025 0.012" rgba="0.9 0.7 0.1 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="right_wheel" joint="right_wheel" class="wheel"/>
    <motor name="left_wheel" joint="left_wheel" class="wheel"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0.0975 1 0 0 0 0 0"/>
  </keyframe>
</mujoco>
