"""What the `ros2 launch` files share, as launch/lib.sh does for the shell scripts.

`graph_node` starts one node of the graph the way `sa_start_named` does: the arm's parameter
file, then the user's extra files, then this node's own values (launch_ros writes a dict under
the node's name, so it wins over the files' sections), `use_sim_time` for every node but the
simulator; and when any node exits the whole launch shuts down (`sa_supervise`: stop all
when one dies). `network_actions` mirrors `--network`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, LogInfo, SetEnvironmentVariable, Shutdown
from launch.launch_context import LaunchContext
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'softarm_control'
ARMS = ('planar', 'limb3d', 'softarm')


def config_file(name: str) -> str:
    """A file of the installed config/ (share/softarm_control/config/NAME)."""
    return os.path.join(get_package_share_directory(PACKAGE), 'config', name)


def arg(context: LaunchContext, name: str) -> str:
    return LaunchConfiguration(name).perform(context)


def common_arguments(only: bool = True) -> list[DeclareLaunchArgument]:
    """The options every launch file takes (lib.sh sa_parse_common); `only` for the graphs."""
    subset = [DeclareLaunchArgument('only', default_value='',
                                    description='start only these nodes (space separated), for a '
                                                'graph spread over several hosts')]
    return [
        *(subset if only else []),
        DeclareLaunchArgument('params_file', default_value='',
                              description='an extra parameter file applied after the shipped one'),
        DeclareLaunchArgument('network', default_value='false', choices=['true', 'false'],
                              description='DDS across hosts (config/fastdds_network.xml); '
                                          'anyone on the subnet can command the arm'),
        DeclareLaunchArgument('view', default_value='false', choices=['true', 'false'],
                              description='serve the live Foxglove view (the viewer node)'),
        DeclareLaunchArgument('view_port', default_value='8765',
                              description="the view's WebSocket port on 127.0.0.1"),
    ]


def view_actions(context: LaunchContext, params_file: str, extra: Sequence[str],
                 sim_time: bool = True) -> list[Any]:
    """view:=true: the viewer node (lib.sh sa_start_view); then open ws://127.0.0.1:PORT in
    Foxglove."""
    if arg(context, 'view') != 'true':
        return []
    port = int(arg(context, 'view_port'))
    return [graph_node('viewer', params_file, sim_time=sim_time, extra=extra,
                       params={'port': port}),
            LogInfo(msg=f'live view: ws://127.0.0.1:{port} (in Foxglove: Open connection -> '
                        'Foxglove WebSocket)')]


def network_actions(context: LaunchContext) -> list[Any]:
    """--network: the shipped multi-host Fast DDS profile and subnet discovery; else this host."""
    if arg(context, 'network') != 'true':
        return [SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')]
    return [SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET'),
            SetEnvironmentVariable('FASTDDS_DEFAULT_PROFILES_FILE',
                                   config_file('fastdds_network.xml')),
            LogInfo(msg='network: DDS discovery on the subnet (config/fastdds_network.xml); '
                        'anyone on it can command the arm')]


def selected(context: LaunchContext, graph: Sequence[str]) -> list[str]:
    """The `only` subset of `graph` (all of it by default); an unknown name is an error."""
    only = arg(context, 'only').split()
    unknown = [n for n in only if n not in graph]
    if unknown:
        raise ValueError(f'only: unknown node(s) {unknown} (nodes: {list(graph)})')
    return only or list(graph)


def extra_files(context: LaunchContext) -> list[str]:
    path = arg(context, 'params_file')
    if path and not os.path.isfile(path):
        raise ValueError(f'params_file: no such file: {path}')
    return [path] if path else []


def graph_node(executable: str, params_file: str, *, name: str | None = None,
               sim_time: bool = True, params: dict[str, Any] | None = None,
               extra: Sequence[str] = ()) -> Node:
    """One node of the graph (see the module docstring)."""
    node = name or executable
    return Node(package=PACKAGE, executable=executable, name=node, output='screen',
                parameters=[params_file, *extra, {'use_sim_time': sim_time, **(params or {})}],
                on_exit=Shutdown(reason=f'{node} exited'))
