"""`colcon build` of the package in a fresh workspace installs every executable of setup.py."""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
VENV_BIN = Path(sys.executable).parent


def _project_files() -> list[str]:
    """Tracked files, plus untracked ones git does not ignore (work in progress)."""
    out = subprocess.run(['git', 'ls-files', '--cached', '--others', '--exclude-standard'],
                         cwd=ROOT, check=True, capture_output=True, text=True).stdout
    return [f for f in out.splitlines() if (ROOT / f).is_file()]


def _node_names() -> list[str]:
    text = (ROOT / 'setup.py').read_text()
    block = text[text.index('NODES = {'):text.index('}', text.index('NODES = {'))]
    return re.findall(r"^\s*'([a-z_]+)':", block, flags=re.M)


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    ws = tmp_path_factory.mktemp('ws')
    src = ws / 'src' / 'softarm_control'
    for rel in _project_files():
        dest = src / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, dest)
    env = {**os.environ, 'PATH': f'{VENV_BIN}:{os.environ["PATH"]}'}
    proc = subprocess.run([str(VENV_BIN / 'colcon'), 'build', '--base-paths', 'src'],
                          cwd=ws, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return ws


def test_every_executable_is_installed(workspace):
    lib = workspace / 'install' / 'softarm_control' / 'lib' / 'softarm_control'
    installed = sorted(p.name for p in lib.iterdir())
    print('installed executables:', ' '.join(installed))
    expected = _node_names()
    assert expected, 'setup.py lists no executables'
    assert sorted(expected) == installed
    for name in installed:
        assert os.access(lib / name, os.X_OK), f'{name} is not executable'


def test_ament_index_marker_and_share(workspace):
    prefix = workspace / 'install' / 'softarm_control'
    assert (prefix / 'share/ament_index/resource_index/packages/softarm_control').is_file()
    assert (prefix / 'share/softarm_control/package.xml').is_file()
    configs = sorted(p.name for p in (prefix / 'share/softarm_control/config').glob('*.yaml'))
    assert {'planar.yaml', 'limb3d.yaml', 'softarm.yaml', 'hardware.yaml'} <= set(configs)
    launches = sorted(p.name for p in (prefix / 'share/softarm_control/launch').glob('*.launch.py'))
    assert launches == ['demo.launch.py', 'hardware.launch.py', 'sim.launch.py']


def test_installed_command_runs_from_the_install_space(workspace):
    """After sourcing install/setup.bash the installed `softarm` imports the installed code."""
    script = (f'source {workspace}/install/setup.bash && '
              f'{workspace}/install/softarm_control/lib/softarm_control/softarm --help && '
              f'python -c "import softarm_msgs, softarm_control; print(softarm_control.__file__)"')
    env = {**os.environ, 'PATH': f'{VENV_BIN}:{os.environ["PATH"]}', 'PYTHONPATH': ''}
    proc = subprocess.run(['bash', '-c', script], cwd=workspace, env=env,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'usage: softarm' in proc.stdout
    assert str(workspace / 'install') in proc.stdout.splitlines()[-1]
