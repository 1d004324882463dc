<mujoco model="point_robot">
  <!-- A planar point robot: two slide joints (x, y), 1 kg, no contacts (docs/method.md section 11). Each axis has
       a PID actuator with inputs [pos, vel, ff], force = kp (pos - q) + kv (vel - qdot) + ff:
       the tracker feeds it the ruckig reference and the feed-forward force m a_ref. -->
  <compiler angle="radian" autolimits="true"/>

  <!-- Semi-implicit Euler: the servo (kv dt / m = 0.24) is well inside its stability range, and
       the feed-forward m a_ref is then exactly the force applied over a step (the implicit
       integrators would treat kv as added inertia). -->
  <option integrator="Euler"/>

  <default>
    <default class="point_robot">
      <geom contype="0" conaffinity="0"/>
      <site group="4"/>
      <default class="axis">
        <joint type="slide" damping="0" armature="0" limited="false"/>
        <!-- omega = 60 rad/s, critically damped for 1 kg: kp = omega^2 m, kv = 2 omega m. -->
        <pid kp="3600" kv="120" input="pos vel ff"/>
      </default>
      <default class="visual">
        <geom type="sphere" size="0.15" rgba="0.2 0.4 0.9 1" group="2"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="robot" pos="0 0 0.15" childclass="point_robot">
      <inertial pos="0 0 0" mass="1" diaginertia="0.009 0.009 0.009"/>
      <joint name="x" class="axis" axis="1 0 0"/>
      <joint name="y" class="axis" axis="0 1 0"/>
      <geom name="robot_body" class="visual"/>
      <site name="robot_center" size="0.02"/>
    </body>
  </worldbody>

  <actuator>
    <pid name="x_servo" class="axis" joint="x"/>
    <pid name="y_servo" class="axis" joint="y"/>
  </actuator>

  <sensor>
    <actuatorfrc name="x_force" actuator="x_servo"/>
    <actuatorfrc name="y_force" actuator="y_servo"/>
  </sensor>
</mujoco>
