/**:
  ros__parameters:
    arm: planar
sofm_controller:
  ros__parameters:
    cameras: [overhead]
    map:
      lattice: [20, 20]
      theta_weight: 0.3
