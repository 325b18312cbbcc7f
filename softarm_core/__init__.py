"""The core softarm_sim and softarm_control both build on (and which imports neither): config, paths,
atomic files, the Arm API, the settle criterion, the drive wire protocol."""

# The public modules (their own __all__ name what each offers).
__all__ = ['arm_api', 'arms', 'atomic_write', 'board', 'config',
           'drive_calibration', 'drive_protocol', 'paths', 'process', 'settle', 'urdf']
