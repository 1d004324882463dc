<mujoco model="diff_drive">
  <!-- A differential-drive robot (TurtleBot-class): a round chassis on two driven wheels and a
       frictionless caster (docs/method.md section 11). The chassis moves on three slide joints
       (x, y, z) and turns about a hinge (yaw); roll and pitch are left out (the floor is flat and
       the three contacts hold the chassis level). Nothing in the model stops it moving sideways
       but the wheels' friction with the floor: the side slip is measured, not assumed away. Each
       wheel has a velocity servo; the tracker turns the unicycle commands (v, omega) into wheel
       speeds. -->
  <compiler angle="radian" autolimits="true"/>

  <!-- implicitfast: the wheel servos' damping (kv) is integrated implicitly, stable at any kv. -->
  <option integrator="implicitfast"/>

  <default>
    <default class="diff_drive">
      <geom contype="0" conaffinity="0"/>
      <site group="4"/>
      <default class="base">
        <joint type="slide" damping="0" armature="0" limited="false"/>
      </default>
      <default class="wheel">
        <joint type="hinge" axis="0 1 0" damping="0.001" armature="0.0001" limited="false"/>
        <!-- The tyre touches the floor (contype 2 meets the floor's conaffinity 2) at one point
             under the axle: a sphere of the wheel's radius. A cylinder touches at both rims,
             which scrub against each other when the robot turns in place. -->
        <geom type="sphere" size="0.05" mass="0.1" contype="2" conaffinity="0" condim="3"
          friction="1.0 0.005 0.0001" group="3"/>
        <default class="wheel_visual">
          <geom type="cylinder" size="0.05 0.01" zaxis="0 1 0" mass="0" contype="0"
            conaffinity="0" rgba="0.1 0.1 0.1 1" group="2"/>
        </default>
        <!-- Torque kv (omega_ref - omega), at most 1 N m (a TurtleBot3 wheel motor stalls at 1.5). -->
        <velocity kv="1.0" forcerange="-1 1"/>
      </default>
      <default class="caster">
        <!-- priority 1: its condim 1 (frictionless) wins over the floor's, a ball caster. -->
        <geom type="sphere" size="0.02" mass="0.05" contype="2" conaffinity="0" condim="1"
          priority="1" rgba="0.6 0.6 0.6 1" group="2"/>
      </default>
      <default class="visual">
        <geom type="cylinder" size="0.15 0.03" mass="2" rgba="0.2 0.4 0.9 1" group="2"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- The body's frame is the midpoint of the wheel axle, x forward: its position is the
         robot's position and its yaw the robot's heading. -->
    <body name="robot" pos="0 0 0.05" childclass="diff_drive">
      <joint name="x" class="base" axis="1 0 0"/>
      <joint name="y" class="base" axis="0 1 0"/>
      <joint name="z" class="base" axis="0 0 1"/>
      <joint name="yaw" type="hinge" axis="0 0 1" damping="0" armature="0" limited="false"/>
      <geom name="robot_body" class="visual" pos="0 0 0.04"/>
      <geom name="heading_marker" type="box" size="0.06 0.015 0.005" pos="0.08 0 0.075"
        mass="0" rgba="1 1 1 1" group="2"/>
      <geom name="caster" class="caster" pos="-0.11 0 -0.03"/>
      <site name="robot_center" size="0.02"/>
      <site name="robot_front" pos="0.15 0 0.04" size="0.015"/>
      <body name="left_wheel" pos="0 0.1 0">
        <joint name="left_wheel" class="wheel"/>
        <geom name="left_tyre" class="wheel"/>
        <geom name="left_wheel_visual" class="wheel_visual"/>
      </body>
      <body name="right_wheel" pos="0 -0.1 0">
        <joint name="right_wheel" class="wheel"/>
        <geom name="right_tyre" class="wheel"/>
        <geom name="right_wheel_visual" class="wheel_visual"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <velocity name="left_motor" class="wheel" joint="left_wheel"/>
    <velocity name="right_motor" class="wheel" joint="right_wheel"/>
  </actuator>

  <sensor>
    <actuatorfrc name="left_torque" actuator="left_motor"/>
    <actuatorfrc name="right_torque" actuator="right_motor"/>
  </sensor>
</mujoco>
