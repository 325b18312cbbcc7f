"""The `ros2 launch` files (launch/*.launch.py, installed to share/softarm_control/launch).

The `launch` package is not installable here, so they are not run: they are compiled, and
their AST is checked against the package: every executable they start is one of setup.py's,
every parameter they set is one the node declares, every config file they name is shipped,
and each mirrors its shell script (same graph of nodes)."""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import pytest

from softarm_core.config import ARMS, field_keys

ROOT = Path(__file__).resolve().parents[3]
LAUNCH_FILES = sorted((ROOT / 'launch').glob('*.launch.py'))
SUPPORT = ROOT / 'softarm_control' / 'launch' / 'graph.py'
ROS_PARAMS = {'use_sim_time'}


def setup_nodes() -> dict[str, str]:
    """setup.py's NODES: executable -> 'module:function'."""
    tree = ast.parse((ROOT / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and any(getattr(t, 'id', '') == 'NODES' for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError('no NODES in setup.py')


def declared_parameters(executable: str) -> set[str]:
    """The parameters the executable's node declares (its declare_config dataclass)."""
    module_name = setup_nodes()[executable].split(':')[0]
    module = importlib.import_module(module_name)
    tree = ast.parse(Path(module.__file__).read_text())
    classes = [n.args[1].id for n in ast.walk(tree) if isinstance(n, ast.Call)
               and getattr(n.func, 'id', '') == 'declare_config' and len(n.args) > 1
               and isinstance(n.args[1], ast.Name)]
    assert classes, f'{module_name}: no declare_config(self, Config)'
    return {k for c in classes for k in field_keys(getattr(module, c))} | ROS_PARAMS


def calls(tree: ast.AST, name: str) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and (getattr(n.func, 'id', None) == name or getattr(n.func, 'attr', None) == name)]


def kw(call: ast.Call, name: str) -> ast.AST | None:
    return next((k.value for k in call.keywords if k.arg == name), None)


def literal_keys(node: ast.AST | None) -> set[str]:
    """Constant keys of a dict literal (ignoring `**spread`)."""
    if not isinstance(node, ast.Dict):
        return set()
    return {k.value for k in node.keys if isinstance(k, ast.Constant)}


def graph_tuple(tree: ast.AST) -> tuple[str, ...] | None:
    for node in tree.body:  # type: ignore[attr-defined]
        if isinstance(node, ast.Assign) and any(getattr(t, 'id', '') == 'GRAPH' for t in node.targets):
            return ast.literal_eval(node.value)
    return None


def test_there_is_a_launch_file_for_every_launch_script():
    scripts = {p.name[:-3] for p in (ROOT / 'launch').glob('*.sh')} - {'lib'}
    assert {p.name[:-len('.launch.py')] for p in LAUNCH_FILES} == scripts


@pytest.mark.parametrize('path', LAUNCH_FILES + [SUPPORT], ids=lambda p: p.name)
def test_launch_file_compiles_and_names_what_exists(path: Path):
    source = path.read_text()
    tree = ast.parse(source, filename=str(path))
    compile(source, str(path), 'exec')
    if path in LAUNCH_FILES:
        assert any(isinstance(n, ast.FunctionDef) and n.name == 'generate_launch_description'
                   for n in tree.body), 'ros2 launch needs generate_launch_description()'
    nodes = setup_nodes()
    starts: list[tuple[str, set[str]]] = []
    for call in calls(tree, 'Node'):
        exe = kw(call, 'executable')
        if isinstance(exe, ast.Constant):
            params = kw(call, 'parameters')
            keys = set().union(*(literal_keys(e) for e in getattr(params, 'elts', [])))
            starts.append((exe.value, keys))
        assert isinstance(kw(call, 'package'), (ast.Name, ast.Constant)), 'Node(package=...)'
        arguments = kw(call, 'arguments')
        if isinstance(exe, ast.Constant) and exe.value == 'softarm' and arguments is not None:
            from softarm_control.cli.main import SUBCOMMANDS
            assert arguments.elts[0].value in SUBCOMMANDS, 'softarm subcommand'
    for call in calls(tree, 'graph_node'):
        if call.args and isinstance(call.args[0], ast.Constant):
            starts.append((call.args[0].value, literal_keys(kw(call, 'params'))))
    for call in calls(tree, '_experiment'):
        starts.append(('experiment', {'stage', 'run_dir', 'map_file', 'steps', 'targets', 'seed'}))
    for exe in graph_tuple(tree) or ():
        starts.append((exe, set()))
    for exe, keys in starts:
        assert exe in nodes, f'{path.name}: executable {exe!r} is not in setup.py NODES'
        unknown = keys - declared_parameters(exe) if keys else set()
        assert not unknown, f'{path.name}: {exe} has no parameter(s) {sorted(unknown)}'
    # config files it names are shipped in config/
    for call in calls(tree, 'config_file'):
        arg = call.args[0]
        if isinstance(arg, ast.Constant):
            assert (ROOT / 'config' / arg.value).is_file(), arg.value
        else:  # f'{arm}.yaml'
            assert all((ROOT / 'config' / f'{arm}.yaml').is_file() for arm in ARMS)


@pytest.mark.parametrize('name', ['sim', 'hardware'])
def test_launch_file_starts_the_graph_of_its_script(name: str):
    script = (ROOT / 'launch' / f'{name}.sh').read_text()
    graph = re.search(r'^GRAPH=\(([^)]*)\)', script, re.M)
    assert graph is not None
    tree = ast.parse((ROOT / 'launch' / f'{name}.launch.py').read_text())
    assert graph_tuple(tree) == tuple(graph.group(1).split())


def test_demo_launch_runs_the_demos_stages():
    tree = ast.parse((ROOT / 'launch' / 'demo.launch.py').read_text())
    stages = {c.args[3].value for c in calls(tree, '_experiment') if len(c.args) > 3}
    assert stages == {'map', 'practice'}
    started = {c.args[0].value for c in calls(tree, 'graph_node')}
    assert started == {'softarm_sim', 'target_detector', 'sofm_controller', 'cerebellar_corrector'}


def test_setup_installs_the_launch_files():
    text = (ROOT / 'setup.py').read_text()
    assert "(f'share/{PACKAGE}/launch', sorted(glob('launch/*.launch.py')))" in text
