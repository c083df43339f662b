<!-- "Tern, coupled": the second test robot (tests/data/other_robot/other.xml) with its shoulder
  girdle coupled to the shoulder by joint equalities, as MyoArm couples its clavicle and scapula to
  the humerus's elevation (docs/robot.md, "Coupled joints"): girdle_lift = 0.3 shoulder_abduct
  (linear), girdle_swing = -0.15 shoulder_flex + 0.04 shoulder_flex^2 (quadratic, to test the
  chain rule beyond a constant slope). Keyframes on the couplings. The rest as Tern:

  "Tern": a small one-arm musculoskeletal robot for bodyimage's tests (tests/data/other_robot).

  Everything here is its own: names, a right arm only, a shoulder girdle of two joints (lift and
  swing) instead of Kengoro's three-joint scapula, a roll-pitch-yaw shoulder, an elbow and two
  wrist servos, ten spatial-tendon muscles in three groups (girdle, shoulder, elbow: Kengoro
  learns the elbow with the shoulder). Straight lines through via points, as bodyimage's
  geometric model draws them. Frames as in docs/architecture.md: x forward, y left, z up; the
  body frame is the `chest` body. Signs (right arm): girdle_lift + = elevation, girdle_swing + =
  retraction; shoulder_abduct + = abduction, shoulder_flex - = flexion (hand forward),
  shoulder_twist + = external rotation; elbow_bend - = flexion.
-->
<mujoco model="tern_coupled">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <default>
    <default class="tern">
      <geom contype="0" conaffinity="0" rgba="0.85 0.82 0.75 1"/>
      <site size="0.004" rgba="0.9 0.3 0.2 1"/>
      <joint damping="0.05" armature="0.002" limited="true"/>
      <tendon width="0.002" rgba="0.8 0.2 0.2 1"/>
      <motor gear="-1" ctrlrange="0 200"/>
      <position kp="5" kv="0.1" forcerange="-2 2"/>
    </default>
  </default>
  <worldbody>
    <light pos="0.5 0 2.5" dir="0 0 -1" directional="true"/>
    <body name="chest" pos="0 0 1.0" childclass="tern">
      <geom name="chest" type="box" size="0.08 0.11 0.14" pos="-0.05 0 -0.1" mass="6"/>
      <site name="levator_origin" pos="-0.01 -0.05 0.09"/>
      <site name="subclavius_origin" pos="0.08 -0.09 -0.08"/>
      <site name="retractor_origin" pos="-0.13 -0.015 -0.12"/>
      <body name="head" pos="-0.02 0 0.13">
        <geom name="head" type="sphere" size="0.07" pos="0 0 0.04" mass="1.5"/>
        <camera name="eye" pos="0.07 0 0.05" xyaxes="0 -1 0 0.6 0 0.8" fovy="70"/>
      </body>
      <body name="girdle" pos="0 -0.03 0">
        <joint name="girdle_lift" axis="-1 0 0" range="-10 30"/>
        <joint name="girdle_swing" axis="0 0 -1" range="-20 20"/>
        <geom name="clavicle" type="capsule" size="0.01" fromto="0 0 0 -0.02 -0.15 0.01" mass="0.3"/>
        <site name="levator_insertion" pos="-0.02 -0.12 0.025"/>
        <site name="subclavius_insertion" pos="0.01 -0.12 -0.01"/>
        <site name="retractor_insertion" pos="-0.09 -0.08 -0.07"/>
        <site name="cuff_out_origin" pos="-0.08 -0.12 -0.05"/>
        <site name="cap_rear_origin" pos="-0.07 -0.13 0.01"/>
        <site name="cap_top_origin" pos="-0.015 -0.18 0.03"/>
        <site name="pectoral_origin" pos="0.02 -0.06 -0.06"/>
        <site name="dorsal_origin" pos="-0.08 -0.09 -0.12"/>
        <body name="humerus" pos="-0.02 -0.16 -0.02">
          <joint name="shoulder_abduct" axis="-1 0 0" range="-10 100"/>
          <joint name="shoulder_flex" axis="0 1 0" range="-100 30"/>
          <joint name="shoulder_twist" axis="0 0 -1" range="-60 60"/>
          <geom name="humerus" type="capsule" size="0.025" fromto="0 0 -0.02 0 0 -0.24" mass="0.5"/>
          <site name="cuff_out_insertion" pos="-0.012 -0.022 -0.01"/>
          <site name="cap_rear_via" pos="-0.02 -0.012 -0.02"/>
          <site name="cap_insertion" pos="0.004 -0.014 -0.12"/>
          <site name="pectoral_insertion" pos="0.018 -0.004 -0.05"/>
          <site name="dorsal_via" pos="-0.012 0.02 -0.03"/>
          <site name="dorsal_insertion" pos="0.012 0.01 -0.06"/>
          <site name="flexor_origin" pos="0.018 0 -0.13"/>
          <site name="extensor_origin" pos="-0.02 0 -0.1"/>
          <site name="extensor_via" pos="-0.024 0 -0.25"/>
          <body name="ulna" pos="0 0 -0.26">
            <joint name="elbow_bend" axis="0 1 0" range="-140 0"/>
            <geom name="ulna" type="capsule" size="0.02" fromto="0 0 -0.01 0 0 -0.21" mass="0.3"/>
            <site name="flexor_insertion" pos="0.015 0 -0.04"/>
            <site name="extensor_insertion" pos="-0.02 0 0.015"/>
            <body name="palm" pos="0 0 -0.23">
              <joint name="wrist_turn" axis="0 0 -1" range="-80 80" damping="0.2"/>
              <joint name="wrist_bend" axis="0 1 0" range="-60 60" damping="0.2"/>
              <geom name="palm" type="box" size="0.035 0.012 0.045" pos="0 0 -0.05" mass="0.15"/>
              <site name="grip" pos="0 0 -0.07"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="levator"><site site="levator_origin"/><site site="levator_insertion"/></spatial>
    <spatial name="subclavius"><site site="subclavius_origin"/><site site="subclavius_insertion"/></spatial>
    <spatial name="retractor"><site site="retractor_origin"/><site site="retractor_insertion"/></spatial>
    <spatial name="cuff_out"><site site="cuff_out_origin"/><site site="cuff_out_insertion"/></spatial>
    <spatial name="cap_rear"><site site="cap_rear_origin"/><site site="cap_rear_via"/><site site="cap_insertion"/></spatial>
    <spatial name="cap_top"><site site="cap_top_origin"/><site site="cap_insertion"/></spatial>
    <spatial name="pectoral"><site site="pectoral_origin"/><site site="pectoral_insertion"/></spatial>
    <spatial name="dorsal"><site site="dorsal_origin"/><site site="dorsal_via"/><site site="dorsal_insertion"/></spatial>
    <spatial name="flexor"><site site="flexor_origin"/><site site="flexor_insertion"/></spatial>
    <spatial name="extensor"><site site="extensor_origin"/><site site="extensor_via"/><site site="extensor_insertion"/></spatial>
  </tendon>
  <equality>
    <joint name="lift_rhythm" joint1="girdle_lift" joint2="shoulder_abduct" polycoef="0 0.3 0 0 0"/>
    <joint name="swing_rhythm" joint1="girdle_swing" joint2="shoulder_flex" polycoef="0 -0.15 0.04 0 0"/>
  </equality>
  <actuator>
    <motor name="levator" tendon="levator"/>
    <motor name="subclavius" tendon="subclavius"/>
    <motor name="retractor" tendon="retractor"/>
    <motor name="cuff_out" tendon="cuff_out"/>
    <motor name="cap_rear" tendon="cap_rear"/>
    <motor name="cap_top" tendon="cap_top"/>
    <motor name="pectoral" tendon="pectoral"/>
    <motor name="dorsal" tendon="dorsal"/>
    <motor name="flexor" tendon="flexor"/>
    <motor name="extensor" tendon="extensor"/>
    <position name="wrist_turn" joint="wrist_turn"/>
    <position name="wrist_bend" joint="wrist_bend"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0.02617995 0 0.0872665 0 0 -0.0872665 0 0"/>
    <key name="initial" qpos="0.1047198 0.161361518 0.349066 -0.872665 0 -1.396263 0 0"/>
  </keyframe>
</mujoco>
