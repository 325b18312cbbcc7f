/**:
  ros__parameters:
    arm: softarm
servo_bridge:
  ros__parameters:
    port: /dev/ttyUSB0                       # the drive's serial line (emulator: its --link path)
    baud: 460800
    calibration_file: drive_calibration.yaml # relative: in this config directory
    min_kpa: 0.0                             # commands outside [min_kpa, max_kpa] are rejected
    max_kpa: 500.0                           # the SoftArm's supply limit per chamber
    watchdog_timeout_s: 0.2                  # vent when no valid pressure_command for this long
    safe_vent_kpa: 0.0                       # every chamber when venting (0 = open to air)
    link_timeout_s: 0.25                     # no encoder frame for this long: link stalled
    reconnect_min_s: 0.1                     # reopen back-off, doubling up to reconnect_max_s
    reconnect_max_s: 2.0
    first_move_kpa_s: 100.0                  # after every vent (start, watchdog, e-stop reset) the
                                             # first movement is slewed at most this fast per chamber
    dry_run: false                           # true: log the pressures, never send them (--dry-run)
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
camera_left:                      # camera --ros-args -r __node:=camera_left --params-file hardware.yaml
  ros__parameters:
    camera: left                  # topics camera/left/...
    source: "0"                  # device index, or a video file / stream URL
    calibration_file: ""         # ROS camera_calibration YAML (in config/), e.g. left_calibration.yaml
    extrinsics_file: ""          # optical frame pose in world (softarm_control.vision.calibration)
    rate_hz: 10.0                # frames per second, on the rig's shared grid
    sync: grid                   # stamped with the grid time: left and right pair for stereo
    width: 640
    height: 480
camera_right:                      # camera --ros-args -r __node:=camera_right --params-file hardware.yaml
  ros__parameters:
    camera: right                  # topics camera/right/...
    source: "2"                  # device index, or a video file / stream URL
    calibration_file: ""         # ROS camera_calibration YAML (in config/), e.g. right_calibration.yaml
    extrinsics_file: ""          # optical frame pose in world (softarm_control.vision.calibration)
    rate_hz: 10.0                # frames per second, on the rig's shared grid
    sync: grid                   # stamped with the grid time: left and right pair for stereo
    width: 640
    height: 480
