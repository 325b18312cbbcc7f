"""Topic and service names of the graph (relative, so a namespace can hold several arms)."""

from softarm_core.arms import pressure_driven

OBJECTS: tuple[str, ...] = ('target', 'hand', 'wrist')
WORLD_FRAME = 'world'

JOINT_STATES = 'joint_states'
PRESSURE_COMMAND = 'pressure_command'
MOTOR_COMMAND = 'motor_command'
JOINT_COMMAND = 'joint_command'
CLOCK = 'clock'
DIAGNOSTICS = 'diagnostics'
SIM_SET_TARGET = 'sim/set_target'
# std_msgs/String, latched: the arm's URDF (the simulator's and the bridge's), as
# robot_state_publisher and RViz read it.
ROBOT_DESCRIPTION = 'robot_description'
# std_msgs/Empty: the simulated cameras' trigger: frames of every camera once the next
# command has moved the arm and it has come to rest (or settle_timeout_s after that
# command). Send it before the command. A real camera node ignores it.
CAMERA_TRIGGER = 'camera/trigger'
# std_msgs/Header, reliable: the simulated cameras took a triggered capture, stamped as its
# frames and joint_states (header.stamp; frame_id empty); sent before the frames render, so
# the next command may go out while they render and travel (an industrial camera's
# "exposure done" signal).
CAMERA_CAPTURED = 'camera/captured'
# std_msgs/Empty: the simulated cameras skip the settle after the next command: no frames
# until the arm is at rest (or settle_timeout_s after that command), then frames at the
# camera rate again, the first of the state at rest. Send it before the command; the
# corrector does for the practice's rests. A real camera node ignores it.
CAMERA_SKIP_SETTLE = 'camera/skip_settle'
# std_msgs/Empty, reliable: any message vents the arm at once and latches the emergency stop
# (servo_bridge refuses commands until its reset service is called).
EMERGENCY_STOP = 'emergency_stop'

# Services (std_srvs). Each node owns the ones under its name.
SIM_RESET = 'sim/reset'                                # Trigger: reset the arm (and target)
SIM_RANDOM_TARGET = 'sim/random_target'                # Trigger: target to a random reachable point
SOFM_SET_BABBLE = 'sofm_controller/set_babble'         # SetBool: true = babble, false = reach
SOFM_SAVE = 'sofm_controller/save'                     # Trigger: save the map to its `map_file`
SOFM_LOAD = 'sofm_controller/load'                     # Trigger: load the map from its `map_file`
SOFM_NEW_MAP = 'sofm_controller/new_map'               # Trigger: a fresh, untrained map
# SetBool: true = reach with visually guided corrections (parameters corrections, tolerance)
SOFM_SET_CORRECTED = 'sofm_controller/set_corrected'
CEREBELLAR_ENABLE = 'cerebellar_corrector/enable'      # SetBool: cerebellar stage on / off
BRIDGE_EMERGENCY_STOP = 'servo_bridge/emergency_stop'  # Trigger: vent now, refuse commands
BRIDGE_RESET_EMERGENCY_STOP = 'servo_bridge/reset_emergency_stop'  # Trigger: accept again
# std_msgs/Bool, latched, optional: true while the sofm_controller babbles (the corrector
# then passes V_s through); nobody publishes it yet, the enable service does the same.
SOFM_BABBLING = 'sofm_controller/babbling'
# diagnostic_msgs/DiagnosticStatus, qos.EVENTS: the corrector's practice progress and outcome,
# one message per event (softarm_msgs.practice.PracticeEvent, convert.practice_to_msg).
CEREBELLAR_PRACTICE = 'cerebellar_corrector/practice'
# diagnostic_msgs/DiagnosticStatus, qos.EVENTS: one message per corrected reach when it is done
# (softarm_msgs.reach.ReachEvent, convert.reach_to_msg).
SOFM_REACH = 'sofm_controller/reach'
# sensor_msgs/JointState, qos.COMMAND: the map's answer to a target frame, the command it sent on
# motor_command for it (position, motor units in [0, 1]) stamped with that frame's image stamp
# (convert.answer_to_msg). motor_command carries no stamp (plain data, as a controller takes
# it), so this is how a consumer knows which target a V_s answers: an answer to an older frame
# may still be in flight when the target has moved.
SOFM_ANSWER = 'sofm_controller/answer'
# diagnostic_msgs/DiagnosticStatus, qos.EVENTS: one message per finished babbling step
# (softarm_msgs.babble.BabbleStepEvent, convert.babble_step_to_msg).
SOFM_BABBLE_STEP = 'sofm_controller/babble_step'


def command_topic(arm: str) -> str:
    """Where the arm takes its commands: `pressure_command` (kPa) or `joint_command` ([0, 1])."""
    return PRESSURE_COMMAND if pressure_driven(arm) else JOINT_COMMAND


def _check_name(kind: str, value: str, allowed: tuple[str, ...] | None = None) -> str:
    if not value or not value.replace('_', '').isalnum():
        raise ValueError(f'{kind} name {value!r} must be a non-empty identifier')
    if allowed is not None and value not in allowed:
        raise ValueError(f'{kind} {value!r} is not one of {allowed}')
    return value


def image_raw(cam: str) -> str:
    return f'camera/{_check_name("camera", cam)}/image_raw'


def camera_info(cam: str) -> str:
    return f'camera/{_check_name("camera", cam)}/camera_info'


def camera_pose(cam: str) -> str:
    return f'camera/{_check_name("camera", cam)}/pose'


def annotated_image(cam: str) -> str:
    return f'camera/{_check_name("camera", cam)}/annotated'


def pixel_point(cam: str, obj: str) -> str:
    """Pixel centroid of `obj` in camera `cam` (PointStamped, x=u, y=v)."""
    return f'camera/{_check_name("camera", cam)}/{_check_name("object", obj, OBJECTS)}_px'


def lattice_px(cam: str) -> str:
    """The map's visual prototypes w_j^r in camera `cam`, pixels (Float64MultiArray, latched)."""
    return f'camera/{_check_name("camera", cam)}/lattice_px'


def visual_point(obj: str) -> str:
    """World position of `obj` triangulated from calibrated cameras."""
    return f'visual/{_check_name("object", obj, OBJECTS)}'


def sim_point(obj: str) -> str:
    """Simulator ground truth of `obj` in `world`: for scoring only."""
    return f'sim/{_check_name("object", obj, OBJECTS)}'


def optical_frame(cam: str) -> str:
    return f'{_check_name("camera", cam)}_optical'
