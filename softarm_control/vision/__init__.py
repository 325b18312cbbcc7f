"""Seeing the arm: marker detection, calibration, stereo, frame sync, the observation r."""

# The public modules (their own __all__ name what each offers).
__all__ = ['annotation', 'board_calibration', 'calibration', 'detector', 'frame_sync',
           'observation', 'observers', 'rendered_observer', 'stereo']
