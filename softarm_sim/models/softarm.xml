<!-- The SoftArm (Bridgestone rubbertuator arm): 4 joints / 5 DOF on a pedestal, human-arm
     proportions (upper arm 0.40 m, forearm 0.36 m, wrist to hand tip 0.20 m: 0.96 m reach).
     DOF, in encoder / motor / pressure-row order: shoulder_yaw (world z), shoulder_pitch,
     elbow, wrist_pitch (about the rotated x axis; positive raises the distal segment) and
     wrist_roll (about the forearm axis; kinematically before wrist_pitch, so roll swings the
     bent hand). The arm points along +y at zero angles.
     Each DOF is driven by an agonist/antagonist pair of McKibben muscles on a pulley; the
     torque is computed every physics step by softarm_sim.muscle and applied through the
     `motor` actuators below (torque, N m). Gravity, joint damping and Coulomb friction
     (frictionloss) act through MuJoCo. Muscle anatomy per DOF (actuator order) is in the
     <custom> numerics: units m, rad.
     Markers (softarm_sim.arms docstring): hand green, wrist blue, target red ring (facing
     the cameras). Cameras `left` and `right`: a stereo pair in front of the arm. -->
<mujoco model="softarm">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 -9.81"/>

  <custom>
    <!-- McKibben muscle resting (inflated-free) radius r0, m -->
    <numeric name="muscle_radius" data="0.015 0.015 0.012 0.008 0.008"/>
    <!-- muscle resting length L0, m -->
    <numeric name="muscle_length" data="0.30 0.30 0.25 0.15 0.15"/>
    <!-- pulley (moment arm) radius R, m: R * half-range / L0 = 0.16 contraction -->
    <numeric name="pulley_radius" data="0.048 0.0686 0.0444 0.024 0.020"/>
    <!-- contraction of both muscles at the joint's centre angle (pre-tension), 1 -->
    <numeric name="pre_contraction" data="0.14 0.14 0.14 0.14 0.14"/>
    <!-- centre angle, rad: agonist and antagonist equally contracted -->
    <numeric name="centre_angle" data="0 -0.2 0.9 0 0"/>
  </custom>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
    <map znear="0.01"/>
  </visual>

  <default>
    <joint type="hinge" axis="1 0 0" armature="0.002"/>
    <geom contype="0" conaffinity="0"/>
    <motor ctrllimited="false"/>
    <default class="marker">
      <geom type="sphere" size="0.033" mass="0"/>
    </default>
    <default class="ring">
      <geom type="capsule" size="0.009" mass="0" material="red"/>
    </default>
  </default>

  <asset>
    <material name="floor" rgba="0.42 0.42 0.42 1" specular="0" shininess="0"/>
    <material name="link" rgba="0.78 0.78 0.78 1" specular="0.2"/>
    <material name="muscle" rgba="0.12 0.12 0.12 1" specular="0.3"/>
    <material name="base" rgba="0.2 0.2 0.2 1"/>
    <material name="red" rgba="1 0 0 1" emission="0.5" specular="0" shininess="0" reflectance="0"/>
    <material name="green" rgba="0 1 0 1" emission="0.5" specular="0" shininess="0" reflectance="0"/>
    <material name="blue" rgba="0 0 1 1" emission="0.5" specular="0" shininess="0" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="top" pos="0 0.5 3.5" dir="0 0 -1" diffuse="0.5 0.5 0.5" specular="0 0 0" castshadow="false"/>
    <geom name="floor" type="plane" size="10 10 0.1" material="floor"/>
    <geom name="pedestal" type="cylinder" size="0.08 0.43" pos="0 0 0.43" material="base"/>
    <body name="workspace_centre" pos="0 0.3 0.9"/>
    <camera name="left" pos="-0.7 2.5 1.6" fovy="50" mode="targetbody" target="workspace_centre"/>
    <camera name="right" pos="0.7 2.5 1.6" fovy="50" mode="targetbody" target="workspace_centre"/>

    <body name="shoulder" pos="0 0 0.95">
      <joint name="shoulder_yaw" axis="0 0 1" range="-1.1 1.1" damping="5" frictionloss="0.5"/>
      <geom type="cylinder" size="0.07 0.05" material="base" mass="2.0"/>
      <body name="upper_arm">
        <joint name="shoulder_pitch" range="-0.97 0.77" damping="7" frictionloss="0.5"/>
        <geom type="capsule" fromto="0 0 0 0 0.40 0" size="0.025" material="link" mass="1.6"/>
        <geom type="capsule" fromto="0 0.03 0.04 0 0.30 0.04" size="0.015" material="muscle" mass="0"/>
        <geom type="capsule" fromto="0 0.03 -0.04 0 0.30 -0.04" size="0.015" material="muscle" mass="0"/>
        <body name="forearm" pos="0 0.40 0">
          <joint name="elbow" range="-0.09 1.89" damping="2" frictionloss="0.3"/>
          <geom type="capsule" fromto="0 0 0 0 0.36 0" size="0.02" material="link" mass="1.0"/>
          <geom type="capsule" fromto="0.035 0.04 0 0.035 0.22 0" size="0.01" material="muscle" mass="0"/>
          <geom type="capsule" fromto="-0.035 0.04 0 -0.035 0.22 0" size="0.01" material="muscle" mass="0"/>
          <body name="wrist" pos="0 0.36 0">
            <joint name="wrist_roll" axis="0 1 0" range="-1.32 1.32" damping="0.15" frictionloss="0.05"/>
            <geom type="sphere" size="0.02" material="link" mass="0.1"/>
            <geom name="wrist_marker" class="marker" material="blue"/>
            <body name="hand">
              <joint name="wrist_pitch" range="-1.1 1.1" damping="0.2" frictionloss="0.05"/>
              <geom type="capsule" fromto="0 0.02 0 0 0.17 0" size="0.018" material="link" mass="0.4"/>
              <geom name="hand_marker" class="marker" size="0.022" pos="0 0.20 0" material="green"/>
            </body>
          </body>
        </body>
      </body>
    </body>

    <!-- The visual target: a red ring (12 capsules, radius 5 cm) around the mocap point,
         its plane facing the cameras (+y). The hand marker (radius 2.2 cm) sits inside the
         ring's hole with room to spare even as the oblique cameras see it, so neither hides
         the other near the target: a ring that touches the hand's image cuts its outline and
         biases its centre (test/unit/vision/test_markers_near_target.py). A larger ring would
         leave the hand more room but moves its own image centre away from the projection of
         the ring's centre (a circle seen obliquely), about 0.1 px at this size. -->
    <body name="target" mocap="true" pos="0.2 0.55 0.9" quat="0.70710678 -0.70710678 0 0">
      <geom class="ring" fromto="0.05 0 0 0.0433 0.025 0"/>
      <geom class="ring" fromto="0.0433 0.025 0 0.025 0.0433 0"/>
      <geom class="ring" fromto="0.025 0.0433 0 0 0.05 0"/>
      <geom class="ring" fromto="0 0.05 0 -0.025 0.0433 0"/>
      <geom class="ring" fromto="-0.025 0.0433 0 -0.0433 0.025 0"/>
      <geom class="ring" fromto="-0.0433 0.025 0 -0.05 0 0"/>
      <geom class="ring" fromto="-0.05 0 0 -0.0433 -0.025 0"/>
      <geom class="ring" fromto="-0.0433 -0.025 0 -0.025 -0.0433 0"/>
      <geom class="ring" fromto="-0.025 -0.0433 0 0 -0.05 0"/>
      <geom class="ring" fromto="0 -0.05 0 0.025 -0.0433 0"/>
      <geom class="ring" fromto="0.025 -0.0433 0 0.0433 -0.025 0"/>
      <geom class="ring" fromto="0.0433 -0.025 0 0.05 0 0"/>
    </body>
  </worldbody>

  <!-- Muscle-pair torques, N m, set every step from softarm_sim.muscle (order = motor order). -->
  <actuator>
    <motor name="shoulder_yaw" joint="shoulder_yaw"/>
    <motor name="shoulder_pitch" joint="shoulder_pitch"/>
    <motor name="elbow" joint="elbow"/>
    <motor name="wrist_pitch" joint="wrist_pitch"/>
    <motor name="wrist_roll" joint="wrist_roll"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 -0.2 0.9 0 0"/>
  </keyframe>
</mujoco>
