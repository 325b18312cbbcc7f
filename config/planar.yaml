/**:
  ros__parameters:
    arm: planar
