"""The import direction between the packages, read from the source (ast) of every module.

    softarm_control -> softarm_sim -> softarm_msgs -> softarm_core

- softarm_core (the shared core) imports none of the other three;
- softarm_msgs (the topic contract) imports only softarm_core;
- softarm_sim imports softarm_core and softarm_msgs, never softarm_control;
- no algorithm module imports rclpy: only softarm_control/nodes/ and softarm_control/ros/ do.

Every import counts, also one inside a function (a lazy import is still a dependency).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ('softarm_core', 'softarm_msgs', 'softarm_sim', 'softarm_control')
#: what each package may import of the others
ALLOWED = {
    'softarm_core': set(),
    'softarm_msgs': {'softarm_core'},
    'softarm_sim': {'softarm_core', 'softarm_msgs'},
    'softarm_control': {'softarm_core', 'softarm_msgs', 'softarm_sim'},
}
ROS_LAYER = ('softarm_control/nodes/', 'softarm_control/ros/')


def imported_modules(source: str, filename: str = '<source>') -> set[str]:
    """Every absolute module name `source` imports, at any depth of the code."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(source, filename)):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module)
    return out


def violations(rel_path: str, source: str) -> list[str]:
    """What module `rel_path` (posix, from the repository root) imports against the rules."""
    package = rel_path.split('/')[0]
    found = []
    for module in sorted(imported_modules(source, rel_path)):
        top = module.split('.')[0]
        if top in PACKAGES and top != package and top not in ALLOWED[package]:
            found.append(f'{rel_path} imports {module}')
        if top == 'rclpy' and not rel_path.startswith(ROS_LAYER):
            found.append(f'{rel_path} imports {module} (rclpy only in nodes/ and ros/)')
    return found


def modules() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob('*.py'))


def test_every_package_is_read():
    found = {p.relative_to(ROOT).parts[0] for p in modules()}
    assert found == set(PACKAGES)
    assert len(modules()) > 50


def test_imports_follow_the_direction():
    bad = [v for p in modules()
           for v in violations(p.relative_to(ROOT).as_posix(), p.read_text())]
    assert not bad, '\n'.join(bad)


@pytest.mark.parametrize('path, source', [
    ('softarm_sim/x.py', 'from softarm_control.learning import sofm\n'),
    ('softarm_sim/x.py', 'def f():\n    import softarm_control.nodes.sim\n'),
    ('softarm_core/x.py', 'from softarm_sim.arms import make_arm\n'),
    ('softarm_core/x.py', 'import softarm_msgs.names\n'),
    ('softarm_msgs/x.py', 'from softarm_sim import arms\n'),
    ('softarm_control/learning/x.py', 'from rclpy.node import Node\n'),
    ('softarm_sim/x.py', 'import rclpy\n'),
])
def test_a_wrong_import_is_found(path, source):
    assert violations(path, source)


@pytest.mark.parametrize('path, source', [
    ('softarm_control/nodes/x.py', 'import rclpy\nfrom softarm_sim.arms import make_arm\n'),
    ('softarm_control/ros/x.py', 'from rclpy.node import Node\n'),
    ('softarm_sim/x.py', 'from softarm_core.arms import ARMS\nfrom softarm_msgs import names\n'),
    ('softarm_msgs/x.py', 'from softarm_core.arms import pressure_driven\n'),
    ('softarm_control/learning/x.py', 'from . import sofm\nimport numpy\n'),
])
def test_an_allowed_import_passes(path, source):
    assert not violations(path, source)
