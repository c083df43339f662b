<!-- Scene of the nominal robot: Kengoro seated on a car seat, floor, lights, an outside camera.
     The steering wheel is added by bodyimage.sim (its geometry lives in bodyimage.robot.wheel). -->
<mujoco model="kengoro scene">
  <include file="kengoro.xml"/>

  <statistic center="0.25 0 0.9" extent="1.0"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="150" elevation="-20" offwidth="1280" offheight="960"/>
    <quality shadowsize="4096"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.2"/>
    <material name="seat" rgba="0.15 0.15 0.17 1"/>
  </asset>

  <worldbody>
    <light pos="0.5 0 2.5" dir="0 0 -1" directional="true"/>
    <light pos="1.5 -1.0 2.0" dir="-0.6 0.4 -0.7" diffuse="0.4 0.4 0.4"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane" contype="0" conaffinity="0"/>
    <!-- Car seat: cushion top at 0.45 m, backrest behind the pelvis. -->
    <geom name="seat_cushion" type="box" size="0.25 0.25 0.05" pos="0.05 0 0.40" material="seat"
          contype="0" conaffinity="0"/>
    <geom name="seat_back" type="box" size="0.05 0.25 0.35" pos="-0.22 0 0.80" euler="0 -10 0"
          material="seat" contype="0" conaffinity="0"/>
    <!-- Outside observer, front-left of the robot, looking at the shoulders and hands. -->
    <camera name="outside" pos="1.35 0.95 1.45" xyaxes="-0.575 0.818 0 -0.28 -0.197 0.94" fovy="45"/>
  </worldbody>
</mujoco>
