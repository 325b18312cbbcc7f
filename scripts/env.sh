# Sourced by the project's scripts: the venv, headless rendering, and DDS kept on this host.
_SOFTARM_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$_SOFTARM_ROOT/.venv/bin/activate"
# The package's executables install to lib/softarm_control (the ament layout, setup.cfg).
export PATH="$_SOFTARM_ROOT/.venv/lib/softarm_control:$PATH"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
export PYOPENGL_PLATFORM="${PYOPENGL_PLATFORM:-egl}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export PYTHONUNBUFFERED=1
