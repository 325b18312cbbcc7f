# launch/hardware.sh --emulate: the emulated cameras of the emulated drive, layered over
# config/hardware.yaml (before any --params file). Each renders its camera of the arm's
# MuJoCo model from the emulator's scene file (scene_file is set by the launch script).
# The calibration files are what `softarm calibrate --emulate` computed from the emulated
# cameras' own images of a chessboard (never the model's matrices); see docs in
# softarm_control/cli/calibrate.py.
camera_left:
  ros__parameters:
    source: emulated
    rate_hz: 10.0                # wall-clock frames per second (the simulator's camera rate)
    width: 640
    height: 480
camera_right:
  ros__parameters:
    source: emulated
    rate_hz: 10.0
    width: 640
    height: 480
