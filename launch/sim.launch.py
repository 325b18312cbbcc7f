"""The node graph on a simulated arm (mirrors launch/sim.sh):

    ros2 launch softarm_control sim.launch.py [arm:=planar|limb3d|softarm]
        [only:='softarm_sim target_detector'] [params_file:=FILE] [network:=true]
        [view:=true] [view_port:=8765]

softarm_sim, target_detector, sofm_controller and cerebellar_corrector with
config/<arm>.yaml (the others on the simulator's clock, use_sim_time); when one exits, all
stop.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction

from softarm_control.launch.graph import (
    ARMS,
    arg,
    common_arguments,
    config_file,
    extra_files,
    graph_node,
    network_actions,
    selected,
    view_actions,
)

GRAPH = ('softarm_sim', 'target_detector', 'sofm_controller', 'cerebellar_corrector')


def _graph(context, *_args, **_kwargs):
    arm_file = config_file(f'{arg(context, "arm")}.yaml')
    extra = extra_files(context)
    return [*network_actions(context),
            *(graph_node(exe, arm_file, sim_time=exe != 'softarm_sim', extra=extra)
              for exe in selected(context, GRAPH)),
            *view_actions(context, arm_file, extra)]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument('arm', default_value='planar', choices=list(ARMS),
                              description='the simulated arm'),
        *common_arguments(),
        OpaqueFunction(function=_graph),
    ])
