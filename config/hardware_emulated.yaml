# launch/hardware.sh --emulate: the emulated cameras of the emulated drive, layered over
# config/hardware.yaml (before any --params file). Each renders its camera of the arm's
# MuJoCo model from the emulator's scene file (scene_file is set by the launch script).
# The calibration files are what `softarm calibrate --emulate` computed from the emulated
# cameras' own images of a chessboard in the MuJoCo scene (never the model's matrices);
# rerun it after changing a camera of the model (test/unit/vision checks they agree).
camera_left:
  ros__parameters:
    source: emulated
    calibration_file: emulated/left_calibration.yaml   # softarm calibrate --emulate
    extrinsics_file: emulated/left_extrinsics.yaml
    rate_hz: 10.0                # wall-clock frames per second (the simulator's camera rate)
    width: 640
    height: 480
camera_right:
  ros__parameters:
    source: emulated
    calibration_file: emulated/right_calibration.yaml   # softarm calibrate --emulate
    extrinsics_file: emulated/right_extrinsics.yaml
    rate_hz: 10.0
    width: 640
    height: 480
