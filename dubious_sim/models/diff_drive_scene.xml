<mujoco model="diff_drive scene">
  <include file="diff_drive.xml"/>

  <!-- Headless tracking at 500 Hz with gravity: the wheels hold the robot by friction with the
       floor (docs/method.md section 11). Only the wheels and caster touch the floor. -->
  <option timestep="0.002" gravity="0 0 -9.81"/>

  <statistic center="0 0 0" extent="10"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="90" elevation="-89"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3"
      width="512" height="512" mark="edge" markrgb="0.8 0.8 0.8"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="top" pos="0 0 10" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="0" conaffinity="2"
      condim="3" friction="1.0 0.005 0.0001"/>
  </worldbody>
</mujoco>
