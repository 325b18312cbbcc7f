"""The command line's `-p` rules as `declare_config` reads them (pure parsing, no rclpy node)."""

from softarm_control.ros.runtime import command_line_params


def test_plain_and_node_qualified_p_rules_of_the_ros_args():
    argv = ['servo_bridge', '--ros-args', '--params-file', 'hardware.yaml',
            '-p', 'port:=/tmp/tty', '--param', 'baud:=115200', '-p', 'use_sim_time:=true',
            '-p', 'gains:=[1.0, 2.5]', '-p', "source:='0'", '-p', 'rate_hz:=0.5']
    assert command_line_params(argv, 'servo_bridge') == {
        'port': '/tmp/tty', 'baud': 115200, 'use_sim_time': True, 'gains': [1.0, 2.5],
        'source': '0', 'rate_hz': 0.5}


def test_node_qualified_rules_win_and_apply_to_their_node_only():
    argv = ['x', '--ros-args', '-p', 'softarm_sim:speed_factor:=2.0', '-p', 'speed_factor:=0.5',
            '-p', 'other:speed_factor:=9.0', '-p', 'speed_factor:=0.7']
    assert command_line_params(argv, 'softarm_sim') == {'speed_factor': 2.0}
    assert command_line_params(argv, 'camera') == {'speed_factor': 0.7}   # the last plain one
    assert command_line_params(argv, '/other') == {'speed_factor': 9.0}


def test_only_inside_ros_args_sections():
    argv = ['bag_replay', '-p', 'rate:=2', '--ros-args', '-p', 'a:=1', '--', '-p', 'b:=2',
            '--ros-args', '-p', 'c:=x']
    assert command_line_params(argv, 'bag_replay') == {'a': 1, 'c': 'x'}
    assert command_line_params(['n', '--ros-args', '-p'], 'n') == {}       # rcl reports it
    assert command_line_params(['n', '--ros-args', '-p', 'novalue'], 'n') == {}
