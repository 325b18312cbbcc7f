/**:
  ros__parameters:
    arm: softarm
