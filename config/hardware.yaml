/**:
  ros__parameters:
    arm: softarm
target_detector:
  ros__parameters:
    cameras: [left, right]   # order of r; each: image_raw, camera_info, pose
    annotate: false            # publish camera/<cam>/annotated (detections drawn)
    min_confidence: 0.0        # weaker detections count as not visible
    camera_timeout_s: 2.0      # wall s without a frame -> "stopped publishing" warning
    max_reprojection_px: 3.0   # worse triangulations are not published
    sync_window: 4             # image stamps kept waiting for the other cameras
    detector:                  # softarm_control.detector.DetectorConfig; HSV in OpenCV units
      target: {h_min: 170, h_max: 10, s_min: 100, v_min: 60}   # red ring (hue wraps)
      hand: {h_min: 45, h_max: 75, s_min: 100, v_min: 60}      # green sphere
      wrist: {h_min: 105, h_max: 135, s_min: 100, v_min: 60}   # blue sphere
      min_area_px: 12.0
      max_area_px: 40000.0
      min_roundness: 0.55
      downscale: 2
      centroid: ellipse        # ellipse (robust to occluding links) | moments
