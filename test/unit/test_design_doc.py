"""docs/design.md documents every topic, service and parameter the nodes declare.

Read from the code: the names in `softarm_msgs.names` (constants, and the per-camera /
per-object name functions with `<cam>` and `<object>` put in), and the fields of every
dataclass a node declares with `declare_config` (dotted keys for nested ones).
"""

from __future__ import annotations

import ast
import importlib
import inspect
from pathlib import Path

from softarm_core.config import field_keys
from softarm_msgs import names

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / 'docs' / 'design.md'
CAM, OBJ = 'CAMX', 'target'


def documented() -> str:
    return DOC.read_text()


def contract_names() -> set[str]:
    """Every topic and service name of the contract, templates as `camera/<cam>/...`."""
    out = {v for k, v in vars(names).items() if k.isupper() and isinstance(v, str)}
    for fname, fn in vars(names).items():
        if fname.startswith('_') or not inspect.isfunction(fn) or fn.__module__ != names.__name__:
            continue
        params = list(inspect.signature(fn).parameters)
        if params == ['cam']:
            out.add(fn(CAM).replace(CAM, '<cam>'))
        elif params == ['obj']:
            out.add(fn(OBJ).replace(OBJ, '<object>'))
        elif params == ['cam', 'obj']:
            out.add(fn(CAM, OBJ).replace(CAM, '<cam>').replace(OBJ, '<object>'))
    return out


def declared_configs() -> dict[str, type]:
    """{node module: the dataclass it passes to declare_config}, read from the node sources."""
    out = {}
    for path in sorted((ROOT / 'softarm_control' / 'nodes').glob('*.py')):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'declare_config':
                module = importlib.import_module(f'softarm_control.nodes.{path.stem}')
                out[path.stem] = getattr(module, node.args[1].id)
    return out


def test_every_topic_and_service_is_in_the_design():
    doc = documented()
    wanted = contract_names()
    assert {'joint_states', 'camera/<cam>/<object>_px', 'sim/reset'} <= wanted
    missing = sorted(n for n in wanted if f'`{n}`' not in doc)
    assert not missing, f'not in docs/design.md: {missing}'


def test_every_node_parameter_is_in_the_design():
    configs = declared_configs()
    assert {'sim', 'sofm_controller', 'cerebellar_corrector', 'experiment'} <= set(configs)
    doc = documented()
    missing = sorted(f'{node}: {key}' for node, cls in configs.items()
                     for key in field_keys(cls) if f'`{key}`' not in doc)
    assert not missing, f'not in docs/design.md: {missing}'

