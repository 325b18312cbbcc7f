/**:
  ros__parameters:
    arm: limb3d
softarm_sim:
  ros__parameters:
    speed_factor: 1.0          # simulated / wall time; 0 = as fast as possible
    joint_state_rate_hz: 250.0 # per simulated second (joint_states, sim/*, clock)
    camera_rate_hz: 10.0       # frames per simulated second, every camera
    publish_cameras: true
    target_seed: 1             # stream of sim/random_target
    model:                     # softarm_sim.arms.ArmConfig
      seed: 0
      camera_width: 640
      camera_height: 480
      settle_velocity: 0.02    # rad/s
      settle_hold_s: 0.1
      settle_timeout_s: 3.0
