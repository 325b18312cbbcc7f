"""Seeing the arm: marker detection, calibration, stereo, frame sync, the observation r."""
