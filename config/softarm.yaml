/**:
  ros__parameters:
    arm: softarm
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
      # the SoftArm's drive (softarm_sim.muscle.PneumaticsConfig): kPa gauge, s, 1/rad
      pneumatics:
        max_kpa: 500.0
        stiffness_kpa: 400.0
        time_constant_s: 0.06
        max_rate_kpa_s: 3000.0
        braid_friction: 0.25
        dahl_sigma: 60.0
      encoder_noise_rad: 0.001
      encoder_resolution_rad: 0.0015339807878856412   # 12-bit encoder, 2 pi / 4096
target_detector:
  ros__parameters:
    cameras: [left, right]   # order of r; each: image_raw, camera_info, pose
    annotate: false            # publish camera/<cam>/annotated (detections drawn)
    min_confidence: 0.0        # weaker detections count as not visible
    camera_timeout_s: 2.0      # wall s without a frame -> "stopped publishing" warning
    max_reprojection_px: 3.0   # worse triangulations are not published
    sync_window: 4             # image stamps kept waiting for the other cameras
    opencv_threads: 1          # cv2.setNumThreads in the node (0 = OpenCV's default)
    detector:                  # softarm_control.vision.detector.DetectorConfig; HSV in OpenCV units
      target: {h_min: 170, h_max: 10, s_min: 100, v_min: 60}   # red ring (hue wraps)
      hand: {h_min: 45, h_max: 75, s_min: 100, v_min: 60}      # green sphere
      wrist: {h_min: 105, h_max: 135, s_min: 100, v_min: 60}   # blue sphere
      min_area_px: 12.0
      max_area_px: 40000.0
      min_roundness: 0.55
      downscale: 2
      centroid: ellipse        # ellipse (robust to occluding links) | moments
sofm_controller:
  ros__parameters:
    correction_secant: false   # not refined: the pneumatic arm came no closer with it
                               # (bench/results/secant-2026-12-21)
    cameras: [left, right]     # order of r (2 normalized pixel coordinates per camera)
    map:                       # softarm_control.learning.sofm.MapConfig
      lattice: [14, 14, 12]    # a 3-D lattice for the 3-D workspace: the best basic map of
                               # those measured on tuning seeds 20 and 21 (bench/results/
                               # lattice-2026-12-20/results.md)
      llm: true                # local Jacobians: the corrected reach (V_s alone is unchanged)
      theta_weight: 0.0        # visual-only input: measured best here (docs/design.md, "Design measurements")
cerebellar_corrector:
  ros__parameters:
    enabled: true              # service cerebellar_corrector/enable switches
    cameras: [left, right]
    max_iterations: 100        # practice movements per task
    wrist_joint: ''            # '' = first joint named wrist*
    memory_file: ''            # map .npz holding the task memory ('' = none)
    workspace_extent_px: 0.0   # px in the images; 0 = from the memory file
    workspace_extent_m: 0.0    # > 0: delta between triangulated points (m)
    stiffness_kpa: 400.0       # pressure_command: total pressure per joint (= softarm_sim's)
    max_kpa: 500.0             # valve limit (= softarm_sim's)
    control_rate_hz: 100.0     # points q per second of a movement
    hold_rate_hz: 20.0         # last command repeated between movements (drive watchdog)
    skip_settle_frames: true   # camera/skip_settle before each rest: no frames while settling
    cerebellum:                # softarm_control.learning.cerebellum.CerebellumConfig
      variant: jacobian_best   # literal | signed | signed_accumulating | signed_best | bipolar_best |
                               # jacobian_best: measured best here, bench/results/scene-2026-12-21
      neurons: 100             # D
      kappa: [0.3]             # one value or one per joint (motor units); limb3d's (untuned here)
      delta_hat: 0.01          # fraction of the workspace extent
      stop_margin: 0.2         # psi = 1 at delta <= 0.8 delta_hat (true error on the threshold otherwise)
      task_tolerance: 0.005    # same task within this fraction of the extent
      adaptive_kappa: false
      kappa_error_ref: 0.05
      kappa_scale_min: 0.05
      kappa_scale_max: 2.0
      seed: 0
    movement:                  # softarm_control.learning.movement.MovementConfig
      duration_s: 0.5
      settle_timeout_s: 3.0
      rest_frames: 3
      confirm_looks: 1         # 2: a success at rest is looked at again on fresh frames
