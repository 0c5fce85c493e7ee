<!--
  T-ball (Stulp & Oudeyer 2012, Section 4.1 / Appendix A), written for pi2cma.

  Frame: robot base at the origin, z up, the robot faces +x; the target area (visual only) is
  the strip 1.0-1.5 m away in -y.  Fixed torso; right arm with 7 hinges (3 shoulder, 1 elbow,
  3 wrist), roughly human link lengths and masses, gravity-compensated; a bat fixed to the hand;
  a ball resting on a tee in front of the robot.  Each joint is driven by a position actuator
  (kp) and a velocity actuator (kv) whose controls are the DMP's desired angle and velocity,
  i.e. PD tracking with velocity feed-forward.  1 ms timestep, implicitfast (the actuator
  damping is integrated implicitly).  Only the bat-ball, ball-tee and ball-floor contacts exist;
  the bat-ball contact is an explicit soft pair (solref 0.05 0.3, see pi2cma.tasks.tball).
-->
<mujoco model="tball">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>
  <size memory="1M"/>

  <visual>
    <global offwidth="640" offheight="480" azimuth="-140" elevation="-20"/>
    <quality shadowsize="2048"/>
  </visual>

  <default>
    <geom contype="0" conaffinity="0" condim="3" friction="0.8 0.005 0.0001"/>
    <joint type="hinge" damping="0.5" armature="0.01"/>
    <default class="robot">
      <geom rgba="0.75 0.75 0.8 1"/>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.35 0.45 0.35" rgb2="0.3 0.4 0.3"
             width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.05"/>
  </asset>

  <worldbody>
    <light pos="0.5 -0.5 3" dir="0 0 -1" diffuse="0.8 0.8 0.8"/>
    <camera name="side" pos="2.8 -0.9 1.4" xyaxes="0.3 0.95 0 -0.3 0.1 0.95"/>
    <camera name="top" pos="0.6 -0.8 4.0" xyaxes="0 1 0 -1 0 0"/>

    <!-- floor: collides with the ball only (contype 1 / conaffinity 2 pairing below) -->
    <geom name="floor" type="plane" size="5 5 0.1" material="grid" contype="1" conaffinity="2"/>
    <!-- target area, visual only: 1.0 <= -y <= 1.5 (drawn 3 m long in x) -->
    <geom name="target" type="box" pos="0.5 -1.25 0.001" size="1.5 0.25 0.001"
          rgba="0.9 0.2 0.2 0.5" group="1"/>

    <!-- fixed torso, visual only -->
    <body name="torso" pos="0 0 0">
      <geom class="robot" name="legs" type="capsule" fromto="0 0 0.05 0 0 0.75" size="0.08"/>
      <geom class="robot" name="chest" type="box" pos="0 0 0.95" size="0.1 0.18 0.22"/>
      <geom class="robot" name="head" type="sphere" pos="0 0 1.32" size="0.1"/>

      <!-- right arm: shoulder at (0, -0.2, 1.1); zero pose points forward along +x -->
      <body name="upper_arm" pos="0 -0.2 1.1" gravcomp="1">
        <joint name="shoulder_yaw" axis="0 0 1"/>
        <joint name="shoulder_pitch" axis="0 1 0"/>
        <joint name="shoulder_roll" axis="1 0 0"/>
        <geom class="robot" name="upper_arm" type="capsule" fromto="0 0 0 0.28 0 0" size="0.04"
              mass="2.0"/>
        <body name="forearm" pos="0.28 0 0" gravcomp="1">
          <joint name="elbow" axis="0 0 1"/>
          <geom class="robot" name="forearm" type="capsule" fromto="0 0 0 0.25 0 0" size="0.035"
                mass="1.2"/>
          <body name="hand" pos="0.25 0 0" gravcomp="1">
            <joint name="wrist_roll" axis="1 0 0"/>
            <joint name="wrist_pitch" axis="0 1 0"/>
            <joint name="wrist_yaw" axis="0 0 1"/>
            <geom class="robot" name="hand" type="box" pos="0.03 0 0" size="0.04 0.03 0.02"
                  mass="0.4"/>
            <!-- bat fixed to the hand: handle + barrel, 0.7 m, 0.5 kg -->
            <geom name="bat_handle" type="capsule" fromto="0.04 0 0 0.32 0 0" size="0.016"
                  mass="0.15" rgba="0.55 0.35 0.15 1"/>
            <geom name="bat" type="capsule" fromto="0.32 0 0 0.70 0 0" size="0.035"
                  mass="0.35" rgba="0.55 0.35 0.15 1"/>
            <site name="bat_tip" pos="0.735 0 0" size="0.01"/>
          </body>
        </body>
      </body>
    </body>

    <!-- tee: a post whose top carries the ball; collides with the ball only -->
    <body name="tee" pos="1.015 -0.2 0">
      <geom name="tee_post" type="cylinder" fromto="0 0 0 0 0 0.69" size="0.012"
            rgba="0.2 0.2 0.2 1"/>
      <geom name="tee_cup" type="cylinder" pos="0 0 0.695" size="0.02 0.005" contype="1"
            conaffinity="2" rgba="0.2 0.2 0.2 1"/>
    </body>

    <body name="ball" pos="1.015 -0.2 0.74">
      <freejoint name="ball"/>
      <geom name="ball" type="sphere" size="0.04" mass="0.06" contype="2" conaffinity="1"
            rgba="1 0.95 0.3 1"/>
    </body>
  </worldbody>

  <contact>
    <!-- soft bat-ball contact: landings vary smoothly with the parameters -->
    <pair name="bat_ball" geom1="bat" geom2="ball" condim="3" solref="0.05 0.3"
          friction="0.5 0.5 0.005 0.0001 0.0001"/>
  </contact>

  <actuator>
    <position name="p_shoulder_yaw" joint="shoulder_yaw" kp="2000"/>
    <position name="p_shoulder_pitch" joint="shoulder_pitch" kp="2000"/>
    <position name="p_shoulder_roll" joint="shoulder_roll" kp="1000"/>
    <position name="p_elbow" joint="elbow" kp="1000"/>
    <position name="p_wrist_roll" joint="wrist_roll" kp="250"/>
    <position name="p_wrist_pitch" joint="wrist_pitch" kp="250"/>
    <position name="p_wrist_yaw" joint="wrist_yaw" kp="250"/>
    <velocity name="v_shoulder_yaw" joint="shoulder_yaw" kv="80"/>
    <velocity name="v_shoulder_pitch" joint="shoulder_pitch" kv="80"/>
    <velocity name="v_shoulder_roll" joint="shoulder_roll" kv="30"/>
    <velocity name="v_elbow" joint="elbow" kv="40"/>
    <velocity name="v_wrist_roll" joint="wrist_roll" kv="5"/>
    <velocity name="v_wrist_pitch" joint="wrist_pitch" kv="10"/>
    <velocity name="v_wrist_yaw" joint="wrist_yaw" kv="10"/>
  </actuator>

  <sensor>
    <framepos name="bat_tip" objtype="site" objname="bat_tip"/>
  </sensor>
</mujoco>
