"""Parameters as ROS 2 users handle them, through the standard parameter services.

- A plain `-p key:=value` wins over the node's own section of a parameter file (rclpy alone
  lets the section shadow it silently), and the node says which file value it replaced.
- Every node's parameters, read with ListParameters / GetParameters as `ros2 param dump`
  does, form a parameter file that the node accepts again, with the same values.
"""

from __future__ import annotations

import ast
import json
import socket
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from helpers.bad_bags import FIXTURE
from softarm_control.ros.graph_probe import GraphTimeout
from softarm_core.paths import arm_config

pytestmark = pytest.mark.integration


def dump_file(params: dict[str, object], node: str, path: Path) -> Path:
    """A parameter file as `ros2 param dump /node` writes it: the fully qualified node name,
    dotted names as nested mappings."""
    tree: dict[str, object] = {}
    for name, value in sorted(params.items()):
        *parents, leaf = name.split('.')
        branch = tree
        for part in parents:
            branch = branch.setdefault(part, {})  # type: ignore[assignment]
        branch[leaf] = value
    path.write_text(yaml.safe_dump({f'/{node}': {'ros__parameters': tree}}))
    return path


def wait_parameters(graph, node: str, timeout: float = 60.0) -> dict[str, object]:
    deadline = time.monotonic() + timeout
    while True:
        graph.assert_alive()
        try:
            return graph.probe.parameters(node, timeout=min(5.0, max(0.5, deadline - time.monotonic())))
        except GraphTimeout:
            if time.monotonic() > deadline:
                raise AssertionError(f'no parameter services of {node}\n{graph.logs()}') from None


def p(key: str, value: object) -> list[str]:
    """`-p key:=value`, the value written as YAML (JSON is YAML)."""
    return ['-p', f'{key}:={json.dumps(value)}']


def test_a_plain_p_override_wins_over_the_nodes_section_and_is_reported(ros_graph):
    # speed_factor and publish_cameras are in the `softarm_sim:` section of config/planar.yaml;
    # the user's `-p` (plain, as people type it) must win.
    ros_graph.start('softarm_sim', '--ros-args', '--params-file', str(arm_config('planar')),
                    *p('speed_factor', 0.5), *p('publish_cameras', False), name='softarm_sim')
    params = wait_parameters(ros_graph, 'softarm_sim')
    assert params['speed_factor'] == 0.5
    assert params['publish_cameras'] is False
    assert params['camera_rate_hz'] == 10.0          # from the file: untouched
    ros_graph.wait_for_topics(['joint_states'], timeout=30)
    log = ros_graph.log('softarm_sim')
    assert 'parameter speed_factor: -p speed_factor:=0.5 from the command line replaces 1.0' in log
    assert 'parameter publish_cameras:' in log
    assert 'cameras off' in log                      # the node runs with the override


def write_clip(path: Path) -> Path:
    """A few grey frames as an MJPG video: a camera source that needs no device."""
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*'MJPG'), 10.0, (160, 120))
    for _ in range(5):
        out.write(np.full((120, 160, 3), 90, np.uint8))
    out.release()
    return path


# Every node of the package, each with what it needs to start and stay up without the rest
# of the graph: (node name, executable arguments before --ros-args, parameter file, -p ...).
def node_cases(tmp: Path) -> list[tuple[str, list[str], str, list[str]]]:
    planar, hardware = str(arm_config('planar')), str(arm_config('hardware'))
    return [
        ('softarm_sim', ['softarm_sim'], planar, p('publish_cameras', False)),
        ('target_detector', ['target_detector'], planar, p('use_sim_time', True)),
        ('sofm_controller', ['sofm_controller'], planar, p('use_sim_time', True)),
        ('cerebellar_corrector', ['cerebellar_corrector'], planar, p('use_sim_time', True)),
        ('servo_bridge', ['servo_bridge'], hardware, p('port', str(tmp / 'no_drive'))),
        # as the planar arm's camera: the experiment of this graph finds only cameras it knows
        ('camera_left', ['camera', '--ros-args', '-r', '__node:=camera_left'], hardware,
         p('source', str(write_clip(tmp / 'clip.avi'))) + p('loop', True) + p('camera', 'overhead')),
        ('experiment', ['experiment'], planar, p('use_sim_time', True) + p('run_dir', str(tmp / 'run'))),
        ('bag_record', ['bag_record', '-o', str(tmp / 'bag')], planar, []),
        ('bag_replay', ['bag_replay', str(FIXTURE), '--loop', '--rate', '0.2'], planar, []),
        ('viewer', ['viewer'], planar, p('port', free_port())),
    ]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_the_cases_cover_every_node_of_the_package(tmp_path):
    tree = ast.parse((Path(__file__).resolve().parents[2] / 'setup.py').read_text())
    nodes = next(ast.literal_eval(n.value) for n in ast.walk(tree) if isinstance(n, ast.Assign)
                 and any(getattr(t, 'id', '') == 'NODES' for t in n.targets))
    started = {exe[0] for _, exe, _, _ in node_cases(tmp_path)}
    assert started == set(nodes) - {'softarm'}   # `softarm` is the offline command, no node


def _start(graph, name: str, exe: list[str], *ros_args: str, tag: str) -> None:
    args = [*exe] if '--ros-args' in exe else [*exe, '--ros-args']
    graph.start(*args, *ros_args, name=f'{name}{tag}')


@pytest.mark.heavy(25)
def test_every_nodes_parameter_dump_is_a_file_it_accepts_again(ros_graph, tmp_path):
    cases = node_cases(tmp_path)
    for name, exe, params_file, overrides in cases:
        _start(ros_graph, name, exe, '--params-file', params_file, *overrides, tag='')
    dumps = {name: wait_parameters(ros_graph, name) for name, *_ in cases}
    # the per-machine keys given as plain -p beat the nodes' sections of hardware.yaml
    assert dumps['servo_bridge']['port'] == str(tmp_path / 'no_drive')
    assert dumps['camera_left']['source'] == str(tmp_path / 'clip.avi')
    for name, *_ in cases:
        ros_graph.stop(name)
    # Each node again, with nothing but its own dump.
    for name, exe, _, _ in cases:
        if name == 'bag_record':
            exe = ['bag_record', '-o', str(tmp_path / 'bag2')]
        path = dump_file(dumps[name], name, tmp_path / f'{name}.dump.yaml')
        _start(ros_graph, name, exe, '--params-file', str(path), tag='_again')
    for name, *_ in cases:
        again = wait_parameters(ros_graph, name)
        assert again == dumps[name], f'{name}: parameters differ after reloading its dump'
    ros_graph.assert_alive()
