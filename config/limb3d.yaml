/**:
  ros__parameters:
    arm: limb3d
