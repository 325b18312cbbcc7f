"""Measured figures in docs/ and in docstrings carry what reproduces them.

The README's figures are checked against their artifacts (test_readme.py). Elsewhere a number
is mostly a setting (a default, a model constant), which needs no citation; a *measured* one
does: a paragraph of docs/*.md or of a docstring that quotes a figure (readme.FIGURE: %, mm,
px, s, ms, min, x) in words that report a measurement (MEASURED) names the command that gives
it, an artifact that holds it, or the test that checks it. The module docstring of a runnable
benchmark (`python -m ...`, it has a `__main__` block) describes its own command.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

from softarm_control.bench import readme

ROOT = Path(__file__).resolve().parents[3]
PACKAGES = ('softarm_control', 'softarm_core', 'softarm_sim', 'softarm_msgs')

#: words that report a measurement, beside a figure
MEASURED = re.compile(r'\b(measured|took|costs?|speed-?up|throughput|steps/s|real-time factor|'
                      r'on this machine|gave|gives|printed|prints)\b', re.I)
#: what reproduces a figure: a command in backticks, a committed artifact, a test file
COMMAND = re.compile(r'`(?:softarm |python -m |launch/|scripts/|pytest |bash )[^`]*`')
TEST_FILE = re.compile(r'\btest/[\w/]+\.py\b')
_FENCE = re.compile(r'^```.*?^```', re.S | re.M)


def _paragraphs(text: str) -> list[str]:
    return [' '.join(p.split()) for p in re.split(r'\n\s*\n', _FENCE.sub('', text))]


def _cites(para: str) -> bool:
    return bool(COMMAND.search(para) or readme._CITED.search(para) or TEST_FILE.search(para))


def uncited(para: str) -> bool:
    """A paragraph that reports a measured figure without what reproduces it."""
    return bool(readme.FIGURE.search(para)) and bool(MEASURED.search(para)) \
        and not _cites(para)


def _docstrings(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text())
    runnable = any(isinstance(n, ast.If) and "__name__" in ast.unparse(n.test)
                   for n in tree.body)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            if isinstance(node, ast.Module) and runnable:
                continue            # a benchmark's own description of what its command prints
            doc = ast.get_docstring(node)
            if doc:
                out.append((getattr(node, 'lineno', 1), doc))
    return out


def _problems() -> list[str]:
    found = []
    for path in sorted((ROOT / 'docs').glob('*.md')):
        found += [f'{path.relative_to(ROOT)}: {p[:160]!r}'
                  for p in _paragraphs(path.read_text()) if uncited(p)]
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob('*.py')):
            for line, doc in _docstrings(path):
                found += [f'{path.relative_to(ROOT)}:{line}: {p[:160]!r}'
                          for p in _paragraphs(doc) if uncited(p)]
    return found


def test_every_measured_figure_in_docs_and_docstrings_names_its_source():
    assert _problems() == []


def test_the_rule_tells_a_measurement_from_a_setting_and_a_cited_one():
    assert uncited('The practice took 1.2 s a movement.')
    assert uncited('Measured on the 2-core machine: 24 ms a babbling step.')
    assert not uncited('`idle_after_s` (5 s) is longer than any settle timeout (3 s).')
    assert not uncited('The practice took 1.2 s a movement (`launch/demo.sh --arm softarm`).')
    assert not uncited('Measured: 0.62 % (bench/results/scene-2026-12-21/results.md).')
    assert not uncited('It reaches 0.1 px (test/unit/vision/test_markers_near_target.py).')
    # a fenced block is code, not prose
    assert _paragraphs('```\nit took 3 s\n```\n') == ['']
