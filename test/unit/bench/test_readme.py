"""The README's figures are the committed benchmark's: the generated block, and nothing else."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from softarm_control.bench import readme

ROOT = Path(__file__).resolve().parents[3]


def test_committed_readme_matches_its_results_json():
    assert readme.problems((ROOT / 'README.md').read_text(), ROOT) == []


def test_a_changed_figure_inside_or_outside_the_block_fails():
    text = (ROOT / 'README.md').read_text()
    block, path, start, stop = readme.block(text)
    # the first row's basic map cell: a mean (one seed) or a mean ± sd (several)
    cell = re.search(r'\| (\d+(?:\.\d+)?)((?: ± [\d.]+)? % \()', block)
    assert cell, block
    changed = f'| {float(cell.group(1)) * 0.9:.3g}{cell.group(2)}'
    edited = text[:start] + block.replace(cell.group(0), changed, 1) + text[stop:]
    assert any('differs' in p for p in readme.problems(edited, ROOT))
    outside = text[:start] + 'The demo reached 0.42 % here.\n' + text[start:]
    assert any('0.42 %' in p for p in readme.problems(outside, ROOT))
    # cited: the figure must be in the artifact its paragraph names, and that must exist
    example = 'docs/examples/demo-planar/results.md'
    mean = readme.FIGURE.search(next(line for line in (ROOT / example).read_text().splitlines()
                                     if line.startswith('- basic: mean'))).group(0)
    cited = text[:start] + f'\nThe demo: {mean},\nper {example}.\n\n' + text[start:]
    assert readme.problems(cited, ROOT) == []
    wrong = cited.replace(f'The demo: {mean}', 'The demo: 42.4242 %')
    assert any('42.4242 % is not in' in p for p in readme.problems(wrong, ROOT))
    missing = cited.replace(example, 'bench/results/x/report.md')
    assert any('cannot be read' in p for p in readme.problems(missing, ROOT))


def test_update_rewrites_only_the_block(tmp_path):
    results = json.loads((ROOT / 'bench/results/2026-12-13/results.json').read_text())
    path = 'bench/results/2026-12-13/results.json'
    target = tmp_path / 'README.md'
    target.write_text(f'# x\n\nbefore\n\n{readme.BEGIN.format(path=path)}\nstale\n{readme.END}\n\nafter\n')
    assert readme.update(target, results, path) is True
    text = target.read_text()
    assert text.startswith('# x\n\nbefore\n\n') and text.endswith('\n\nafter\n')
    assert 'stale' not in text and readme.section(results, path) in text
    assert readme.update(target, results, path) is False        # unchanged the second time
    target.write_text('no block here\n')
    with pytest.raises(readme.ReadmeError, match='no generated results block'):
        readme.update(target, results, path)


@pytest.mark.parametrize('figure', ['251 s', '3.5 min', '0.4 px', '12 ms'])
def test_times_and_pixels_outside_the_block_are_figures_too(figure):
    text = (ROOT / 'README.md').read_text()
    _, _, start, _ = readme.block(text)
    outside = text[:start] + f'\nThe run took {figure} here.\n\n' + text[start:]
    assert any(figure in p for p in readme.problems(outside, ROOT))
    # a parameter's default may cite the module that defines it, and must be in it
    cited = text[:start] + ('\nA silent node is warned about after 2 s (softarm_control/params/'
                            'experiment.py).\n\n') + text[start:]
    assert readme.problems(cited, ROOT) == []
    wrong = cited.replace('after 2 s', 'after 987 s')
    assert any('987 s is not in' in p for p in readme.problems(wrong, ROOT))
