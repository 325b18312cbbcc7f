"""Every package names its public modules in `__all__`, and every module is named there."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = sorted({p.parent for top in ('softarm_core', 'softarm_msgs', 'softarm_sim',
                                        'softarm_control')
                   for p in (ROOT / top).rglob('__init__.py')})


def _all(init: Path) -> list[str] | None:
    for node in ast.parse(init.read_text()).body:
        if isinstance(node, ast.Assign) and any(getattr(t, 'id', '') == '__all__'
                                                for t in node.targets):
            return list(ast.literal_eval(node.value))
    return None


@pytest.mark.parametrize('pkg', PACKAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_package_declares_its_public_api(pkg: Path):
    names = _all(pkg / '__init__.py')
    assert names is not None, f'{pkg.relative_to(ROOT)}/__init__.py has no __all__'
    assert ast.get_docstring(ast.parse((pkg / '__init__.py').read_text())), 'no docstring'
    if pkg.name == 'softarm_msgs':
        return      # the contract's top level exports its error type; its modules are public
    modules = {p.stem for p in pkg.glob('*.py') if not p.stem.startswith('_')} | \
        {p.parent.name for p in pkg.glob('*/__init__.py')}
    assert sorted(names) == sorted(modules), \
        f'{pkg.relative_to(ROOT)}: __all__ {sorted(names)} != modules {sorted(modules)}'
