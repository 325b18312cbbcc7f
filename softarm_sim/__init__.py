"""softarm_sim: MuJoCo models of the paper's arms, muscles, cameras, drive emulator, sim node."""

import os as _os

# Headless rendering by default (no display on the robot PC or in CI). MuJoCo reads these
# when it is first imported, so they are set here, before any submodule imports it; an
# explicit choice (e.g. MUJOCO_GL=osmesa or glfw) is kept.
_os.environ.setdefault('MUJOCO_GL', 'egl')
if _os.environ['MUJOCO_GL'] in ('egl', 'osmesa'):
    _os.environ.setdefault('PYOPENGL_PLATFORM', _os.environ['MUJOCO_GL'])

# The public modules (their own __all__ name what each offers).
__all__ = ['arms', 'calibration_board', 'cameras', 'drive_emulator', 'emulated_camera',
           'muscle', 'sim_runner', 'urdf']
