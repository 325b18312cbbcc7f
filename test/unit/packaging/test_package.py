"""What a user with a full ROS 2 install relies on: package.xml declares every dependency
the code imports (rosdep keys), and the code runs on the Python of Humble, Jazzy and Kilted
(3.10-3.12: nothing 3.11-only; ruff.toml's target-version is py310)."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

from catkin_pkg.package import parse_package

ROOT = Path(__file__).resolve().parents[3]
PACKAGES = ('softarm_control', 'softarm_core', 'softarm_msgs', 'softarm_sim')
#: top-level import -> the rosdep key that provides it (ROS packages are their own key)
ROSDEP_KEYS = {
    'numpy': 'python3-numpy', 'cv2': 'python3-opencv', 'yaml': 'python3-yaml',
    'serial': 'python3-serial', 'matplotlib': 'python3-matplotlib',
    'ruamel': 'python3-ruamel.yaml', 'mujoco': 'python3-mujoco-pip',
    'rosbags': 'python3-rosbags-pip', 'mcap': 'python3-mcap-pip',
    'minisom': 'python3-minisom-pip', 'foxglove': 'python3-foxglove-sdk-pip',
    'psutil': 'python3-psutil', 'susi': 'python3-susi-pip',
}
ROS_PACKAGES = {'rclpy', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs', 'sensor_msgs',
                'geometry_msgs', 'std_srvs', 'rosgraph_msgs', 'diagnostic_msgs',
                'ament_index_python', 'launch', 'launch_ros'}


def sources() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob('*.py'))


def top_level_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name.split('.')[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split('.')[0])
    return names


def test_package_xml_is_valid_format_3_and_declares_every_import():
    package = parse_package(str(ROOT / 'package.xml'))
    package.validate()
    assert package.package_format == 3 and package.name == 'softarm_control'
    declared = {d.name for d in package.exec_depends}
    third_party = {}
    for path in sources():
        for name in top_level_imports(path) - set(sys.stdlib_module_names) - set(PACKAGES) \
                - {'__future__'}:
            third_party.setdefault(name, path.relative_to(ROOT))
    unknown = {n: str(p) for n, p in third_party.items() if n not in ROSDEP_KEYS and n not in ROS_PACKAGES}
    assert not unknown, f'imports with no rosdep key in this test (add one, and to package.xml): {unknown}'
    missing = {n: str(p) for n, p in third_party.items()
               if ROSDEP_KEYS.get(n, n) not in declared}
    assert not missing, f'package.xml lacks the exec_depend of: {missing}'


# Python 3.11+ only: modules, names and syntax the Python of Humble (3.10) does not have.
NEW_MODULES = {'tomllib'}
NEW_NAMES = {
    'typing': {'Self', 'Never', 'LiteralString', 'assert_never', 'reveal_type', 'TypeVarTuple',
               'Unpack', 'Required', 'NotRequired', 'assert_type', 'dataclass_transform',
               'override', 'TypeAliasType'},
    'datetime': {'UTC'}, 'enum': {'StrEnum', 'ReprEnum', 'verify', 'EnumCheck'},
    'contextlib': {'chdir'}, 'asyncio': {'TaskGroup', 'timeout', 'Runner'},
    'hashlib': {'file_digest'}, 'operator': {'call'}, 'math': {'cbrt', 'exp2'},
}
NEW_BUILTINS = {'ExceptionGroup', 'BaseExceptionGroup'}


def python_311_uses(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [a.name for a in node.names if a.name.split('.')[0] in NEW_MODULES]
        elif isinstance(node, ast.ImportFrom) and node.module:
            if node.module.split('.')[0] in NEW_MODULES:
                found.append(node.module)
            found += [f'{node.module}.{a.name}' for a in node.names
                      if a.name in NEW_NAMES.get(node.module, ())]
        elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
            if node.attr in NEW_NAMES.get(node.value.id, ()):
                found.append(f'{node.value.id}.{node.attr}')
        elif isinstance(node, ast.Name) and node.id in NEW_BUILTINS:
            found.append(node.id)
        elif type(node).__name__ == 'TryStar':
            found.append('except*')
        elif isinstance(node, ast.Attribute) and node.attr == 'add_note':
            found.append('BaseException.add_note')
    return [f'{path.name}: {n}' for n in found]


def test_no_python_311_only_stdlib_or_syntax():
    files = sources() + sorted((ROOT / 'scripts').glob('*.py')) + sorted((ROOT / 'launch').glob('*.py')) \
        + sorted((ROOT / 'test').rglob('*.py'))
    uses = [u for f in files for u in python_311_uses(f)]
    assert not uses, f'3.11+ only (Humble has Python 3.10): {uses}'


def test_the_checker_finds_what_it_looks_for(tmp_path: Path):
    probe = tmp_path / 'probe.py'
    probe.write_text('import tomllib\nfrom typing import Self\nimport datetime\nx = datetime.UTC\n'
                     'try:\n    pass\nexcept* ValueError:\n    pass\nraise ExceptionGroup("a", [])\n')
    found = ' '.join(python_311_uses(probe))
    for name in ('tomllib', 'typing.Self', 'datetime.UTC', 'except*', 'ExceptionGroup'):
        assert name in found, found


def test_ruff_targets_the_oldest_python():
    text = (ROOT / 'ruff.toml').read_text()
    assert 'target-version = "py310"' in text
