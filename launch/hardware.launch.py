"""The node graph on the real arm (mirrors launch/hardware.sh):

    ros2 launch softarm_control hardware.launch.py port:=/dev/ttyUSB0
        [emulate:=true] [dry_run:=true] [camera:=false] [only:='servo_bridge camera']
        [params_file:=FILE] [network:=true] [view:=true]

servo_bridge on the drive's serial line, one `camera` node per `camera_<name>:` section of
config/hardware.yaml, target_detector, sofm_controller and cerebellar_corrector, all on
wall-clock time. emulate:=true runs `softarm emulate-drive` (the MuJoCo SoftArm behind the
drive protocol on a pseudo-terminal at `port`, a temporary path if none is given) and
emulated cameras (config/hardware_emulated.yaml) instead of the hardware; dry_run:=true makes
servo_bridge log the pressures it would send and never send them.
"""

import os
import tempfile

import yaml
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, Shutdown
from launch_ros.actions import Node

from softarm_control.launch.graph import (
    PACKAGE,
    arg,
    common_arguments,
    config_file,
    extra_files,
    graph_node,
    network_actions,
    selected,
    view_actions,
)

GRAPH = ('servo_bridge', 'camera', 'target_detector', 'sofm_controller', 'cerebellar_corrector')


def _cameras(hardware_file: str) -> list[str]:
    """The `camera_<name>` node sections of the hardware parameter file."""
    with open(hardware_file) as f:
        sections = yaml.safe_load(f) or {}
    return sorted(s for s in sections if str(s).startswith('camera_'))


def _graph(context, *_args, **_kwargs):
    hardware = config_file('hardware.yaml')
    nodes = selected(context, GRAPH)
    if arg(context, 'camera') != 'true':
        nodes = [n for n in nodes if n != 'camera']
    emulate = arg(context, 'emulate') == 'true'
    port = arg(context, 'port')
    extra = extra_files(context)
    actions = list(network_actions(context))
    camera_params: dict = {}
    if emulate:
        scratch = tempfile.mkdtemp(prefix='softarm_emulated_')
        port = port or os.path.join(scratch, 'drive')
        scene = os.path.join(scratch, 'scene')
        actions.append(Node(package=PACKAGE, executable='softarm', name='emulate_drive',
                            arguments=['emulate-drive', '--link', port, '--scene', scene],
                            output='screen', on_exit=Shutdown(reason='emulate-drive exited')))
        extra = [config_file('hardware_emulated.yaml'), *extra]
        camera_params = {'scene_file': scene}
    elif not port and 'servo_bridge' in nodes:
        raise ValueError('port:=/dev/ttyX is required (or emulate:=true)')
    for exe in nodes:
        if exe == 'servo_bridge':
            actions.append(graph_node('servo_bridge', hardware, sim_time=False, extra=extra,
                                      params={'port': port,
                                              'dry_run': arg(context, 'dry_run') == 'true'}))
        elif exe == 'camera':
            cams = _cameras(hardware)
            if not cams:
                raise ValueError('no camera_<name>: section in config/hardware.yaml '
                                 '(add one per camera, or camera:=false)')
            actions += [graph_node('camera', hardware, name=cam, sim_time=False, extra=extra,
                                   params=camera_params) for cam in cams]
        else:
            actions.append(graph_node(exe, hardware, sim_time=False, extra=extra))
    return actions + view_actions(context, hardware, extra, sim_time=False)


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument('port', default_value='', description="the drive's serial line"),
        DeclareLaunchArgument('emulate', default_value='false', choices=['true', 'false'],
                              description='emulated drive and cameras instead of the hardware'),
        DeclareLaunchArgument('dry_run', default_value='false', choices=['true', 'false'],
                              description='log the pressures, never send them to the drive'),
        DeclareLaunchArgument('camera', default_value='true', choices=['true', 'false'],
                              description='start the camera nodes (false: images come from '
                                          'elsewhere)'),
        *common_arguments(),
        OpaqueFunction(function=_graph),
    ])
