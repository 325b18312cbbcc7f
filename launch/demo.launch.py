"""The paper's experiment over the node graph (mirrors launch/demo.sh):

    ros2 launch softarm_control demo.launch.py [arm:=planar] [steps:=3000] [targets:=10]
        [seed:=1] [speed:=0] [autosave_every:=100] [run_dir:=DIR] [params_file:=FILE]
        [network:=true] [view:=true] [view_port:=8765]

The graph of sim.launch.py and the `experiment` node: stage map (untrained baseline,
babbling, basic reaches); then stage practice, whose experiment hands the workspace extent
the babbling measured to cerebellar_corrector as a parameter (no restart; its task memory
goes into the map file). Results in
run_dir (default runs/<UTC time>): results.json, results.md, map.npz, plots.
"""

import os
import time

from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    LogInfo,
    OpaqueFunction,
    RegisterEventHandler,
    Shutdown,
)
from launch.event_handlers import OnProcessExit
from launch_ros.actions import Node

from softarm_control.launch.graph import (
    ARMS,
    PACKAGE,
    arg,
    common_arguments,
    config_file,
    extra_files,
    graph_node,
    network_actions,
    view_actions,
)


def _experiment(arm_file: str, extra: list[str], run: dict, stage: str) -> Node:
    # Not graph_node: its normal end is the next step, not the end of the launch.
    return Node(package=PACKAGE, executable='experiment', name='experiment', output='screen',
                parameters=[arm_file, *extra, {'use_sim_time': True, 'stage': stage, **run}])


def _demo(context, *_args, **_kwargs):
    arm = arg(context, 'arm')
    arm_file = config_file(f'{arm}.yaml')
    extra = extra_files(context)
    run_dir = os.path.abspath(arg(context, 'run_dir') or
                              os.path.join('runs', time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())))
    os.makedirs(run_dir, exist_ok=True)
    map_file = os.path.join(run_dir, 'map.npz')
    run = {'run_dir': run_dir, 'map_file': map_file, 'steps': int(arg(context, 'steps')),
           'targets': int(arg(context, 'targets')), 'seed': int(arg(context, 'seed'))}
    sim = graph_node('softarm_sim', arm_file, sim_time=False, extra=extra,
                     params={'speed_factor': float(arg(context, 'speed'))})
    detector = graph_node('target_detector', arm_file, extra=extra)
    controller = graph_node('sofm_controller', arm_file, extra=extra,
                            params={'map_file': map_file,
                                    'autosave_every': int(arg(context, 'autosave_every'))})
    # Passes V_s through until the practice stage sets its workspace_extent_px.
    corrector = graph_node('cerebellar_corrector', arm_file, extra=extra,
                           params={'memory_file': map_file})
    map_stage = _experiment(arm_file, extra, run, 'map')

    def practice(event, _context):
        if event.returncode != 0:
            return [LogInfo(msg=f'experiment (stage map) failed with code {event.returncode}'),
                    Shutdown(reason='map stage failed')]
        practice_stage = _experiment(arm_file, extra, run, 'practice')
        return [practice_stage,
                RegisterEventHandler(OnProcessExit(
                    target_action=practice_stage,
                    on_exit=[LogInfo(msg=f'results in {run_dir}/results.md'),
                             Shutdown(reason='experiment done')]))]

    return [*network_actions(context), sim, detector, controller, corrector,
            *view_actions(context, arm_file, extra), map_stage,
            RegisterEventHandler(OnProcessExit(target_action=map_stage, on_exit=practice))]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument('arm', default_value='planar', choices=list(ARMS)),
        DeclareLaunchArgument('steps', default_value='3000', description='babbling steps'),
        DeclareLaunchArgument('targets', default_value='10', description='test targets'),
        DeclareLaunchArgument('seed', default_value='1', description='seed of the test targets'),
        DeclareLaunchArgument('speed', default_value='0',
                              description='simulated seconds per wall second (0 = as fast as '
                                          'possible)'),
        DeclareLaunchArgument('autosave_every', default_value='100',
                              description='babbling steps between map autosaves'),
        DeclareLaunchArgument('run_dir', default_value='', description='results folder'),
        *common_arguments(only=False),
        OpaqueFunction(function=_demo),
    ])
