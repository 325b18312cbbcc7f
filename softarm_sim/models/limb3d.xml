<!-- The paper's closing case: a 3-segment limb moving in 3-D with 4 DOF, position servos.
     shoulder_yaw (world z), shoulder_pitch, elbow, wrist (pitch, all about the rotated x axis;
     positive raises the distal segment). The limb points along +y at zero angles; gravity
     loads the pitch servos (finite servo gain: a small, posture-dependent droop).
     Units: m, kg, rad. Markers (softarm_sim.arms docstring): hand green, wrist blue,
     target red ring (facing the cameras). Cameras `left` and `right`: a stereo pair in front
     of the limb, aimed at the workspace centre. -->
<mujoco model="limb3d">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 -9.81"/>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
    <map znear="0.01"/>
  </visual>

  <default>
    <joint type="hinge" axis="1 0 0" damping="3" armature="0.01"/>
    <geom contype="0" conaffinity="0"/>
    <position kp="300" dampratio="1"/>
    <default class="marker">
      <geom type="sphere" size="0.03" mass="0"/>
    </default>
    <default class="ring">
      <geom type="capsule" size="0.008" mass="0" material="red"/>
    </default>
  </default>

  <asset>
    <material name="floor" rgba="0.42 0.42 0.42 1" specular="0" shininess="0"/>
    <material name="link" rgba="0.78 0.78 0.78 1" specular="0.2"/>
    <material name="base" rgba="0.2 0.2 0.2 1"/>
    <material name="red" rgba="1 0 0 1" emission="0.5" specular="0" shininess="0" reflectance="0"/>
    <material name="green" rgba="0 1 0 1" emission="0.5" specular="0" shininess="0" reflectance="0"/>
    <material name="blue" rgba="0 0 1 1" emission="0.5" specular="0" shininess="0" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="top" pos="0 0.5 3" dir="0 0 -1" diffuse="0.5 0.5 0.5" specular="0 0 0" castshadow="false"/>
    <geom name="floor" type="plane" size="10 10 0.1" material="floor"/>
    <geom name="pedestal" type="cylinder" size="0.06 0.4" pos="0 0 0.4" material="base"/>
    <body name="workspace_centre" pos="0 0.25 0.8"/>
    <camera name="left" pos="-0.6 2.1 1.4" fovy="50" mode="targetbody" target="workspace_centre"/>
    <camera name="right" pos="0.6 2.1 1.4" fovy="50" mode="targetbody" target="workspace_centre"/>

    <body name="shoulder" pos="0 0 0.85">
      <joint name="shoulder_yaw" axis="0 0 1" range="-1.0 1.0"/>
      <geom type="sphere" size="0.04" material="base"/>
      <body name="upper_arm">
        <joint name="shoulder_pitch" range="-1.0 0.8"/>
        <geom type="capsule" fromto="0 0 0 0 0.30 0" size="0.022" material="link" mass="0.6"/>
        <body name="forearm" pos="0 0.30 0">
          <joint name="elbow" range="0 2.0"/>
          <geom type="capsule" fromto="0 0 0 0 0.25 0" size="0.018" material="link" mass="0.4"/>
          <body name="hand" pos="0 0.25 0">
            <joint name="wrist" range="-1.2 1.2"/>
            <geom type="capsule" fromto="0 0 0 0 0.15 0" size="0.014" material="link" mass="0.15"/>
            <geom name="wrist_marker" class="marker" material="blue"/>
            <geom name="hand_marker" class="marker" size="0.022" pos="0 0.15 0" material="green"/>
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
    <body name="target" mocap="true" pos="0.15 0.45 0.75" quat="0.70710678 -0.70710678 0 0">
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

  <actuator>
    <position name="shoulder_yaw" joint="shoulder_yaw" ctrlrange="-1.0 1.0"/>
    <position name="shoulder_pitch" joint="shoulder_pitch" ctrlrange="-1.0 0.8"/>
    <position name="elbow" joint="elbow" ctrlrange="0 2.0" kp="200"/>
    <position name="wrist" joint="wrist" ctrlrange="-1.2 1.2" kp="60"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 -0.1 1.0 0" ctrl="0 -0.1 1.0 0"/>
  </keyframe>
</mujoco>
