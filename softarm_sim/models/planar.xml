<!-- The paper's planar arm: 3 segments in the horizontal plane (shoulder fixed at the origin),
     hinge joints shoulder / elbow / wrist about world z, each set by a position servo.
     Units: m, kg, rad. The arm rests on frictionless bearings in the plane, so gravity does not
     load the joints (as in the paper's simulation).
     Markers (softarm_sim.arms docstring): hand green, wrist blue, target red ring.
     The markers ride 3 cm above the links so that the overhead camera always sees them. -->
<mujoco model="planar">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
    <map znear="0.01"/>
  </visual>

  <default>
    <joint type="hinge" axis="0 0 1" damping="1.5" armature="0.005"/>
    <geom contype="0" conaffinity="0"/>
    <position kp="40" dampratio="1"/>
    <default class="marker">
      <geom type="sphere" size="0.02" mass="0"/>
    </default>
    <default class="ring">
      <geom type="capsule" size="0.007" mass="0" material="red"/>
    </default>
  </default>

  <asset>
    <material name="floor" rgba="0.42 0.42 0.42 1" specular="0" shininess="0"/>
    <material name="link" rgba="0.78 0.78 0.78 1" specular="0.2"/>
    <material name="base" rgba="0.2 0.2 0.2 1"/>
    <!-- Markers: pure saturated colours; emission keeps them bright, no specular so their
         hue and saturation stay pure under any lighting. -->
    <material name="red" rgba="1 0 0 1" emission="0.5" specular="0" shininess="0" reflectance="0"/>
    <material name="green" rgba="0 1 0 1" emission="0.5" specular="0" shininess="0" reflectance="0"/>
    <material name="blue" rgba="0 0 1 1" emission="0.5" specular="0" shininess="0" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="top" pos="0 0.3 3" dir="0 0 -1" diffuse="0.5 0.5 0.5" specular="0 0 0" castshadow="false"/>
    <geom name="floor" type="plane" size="2 2 0.1" material="floor"/>
    <geom name="base" type="cylinder" size="0.05 0.025" pos="0 0 0.025" material="base"/>
    <camera name="overhead" pos="0 0.1 1.6" fovy="45" mode="fixed"/>

    <body name="upper_arm" pos="0 0 0.06">
      <joint name="shoulder" range="-1.5708 1.5708"/>
      <geom type="capsule" fromto="0 0 0 0 0.30 0" size="0.02" material="link"/>
      <body name="forearm" pos="0 0.30 0">
        <joint name="elbow" range="0 2.6"/>
        <geom type="capsule" fromto="0 0 0 0 0.25 0" size="0.018" material="link"/>
        <body name="hand" pos="0 0.25 0">
          <joint name="wrist" range="-1.5708 1.5708"/>
          <geom type="capsule" fromto="0 0 0 0 0.15 0" size="0.014" material="link"/>
          <geom name="wrist_marker" class="marker" pos="0 0 0.03" material="blue"/>
          <geom name="hand_marker" class="marker" pos="0 0.15 0.03" material="green"/>
        </body>
      </body>
    </body>

    <!-- The visual target: a red ring (12 capsules, radius 4.5 cm) around the mocap point, so
         the hand marker stays visible inside it when the hand reaches the target. -->
    <body name="target" mocap="true" pos="0.3 0.35 0.09">
      <geom class="ring" fromto="0.045 0 0 0.03897 0.0225 0"/>
      <geom class="ring" fromto="0.03897 0.0225 0 0.0225 0.03897 0"/>
      <geom class="ring" fromto="0.0225 0.03897 0 0 0.045 0"/>
      <geom class="ring" fromto="0 0.045 0 -0.0225 0.03897 0"/>
      <geom class="ring" fromto="-0.0225 0.03897 0 -0.03897 0.0225 0"/>
      <geom class="ring" fromto="-0.03897 0.0225 0 -0.045 0 0"/>
      <geom class="ring" fromto="-0.045 0 0 -0.03897 -0.0225 0"/>
      <geom class="ring" fromto="-0.03897 -0.0225 0 -0.0225 -0.03897 0"/>
      <geom class="ring" fromto="-0.0225 -0.03897 0 0 -0.045 0"/>
      <geom class="ring" fromto="0 -0.045 0 0.0225 -0.03897 0"/>
      <geom class="ring" fromto="0.0225 -0.03897 0 0.03897 -0.0225 0"/>
      <geom class="ring" fromto="0.03897 -0.0225 0 0.045 0 0"/>
    </body>
  </worldbody>

  <actuator>
    <position name="shoulder" joint="shoulder" ctrlrange="-1.5708 1.5708"/>
    <position name="elbow" joint="elbow" ctrlrange="0 2.6"/>
    <position name="wrist" joint="wrist" ctrlrange="-1.5708 1.5708" kp="15"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 1.3 0" ctrl="0 1.3 0"/>
  </keyframe>
</mujoco>
