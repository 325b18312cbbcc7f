"""The benchmark's outputs: machine description, results.json, report.md, PNG plots.

Pure formatting of the results dict that `bench_cli` assembles (no measurement here).
Files are written to a temporary name and renamed, so an interrupted run leaves no half file.
"""

from __future__ import annotations

import json
import math
import os
import platform
from pathlib import Path
from typing import Any

import numpy as np

from softarm_core import atomic_write
from softarm_core.arms import ARMS

#: literature anchors (docs/design.md, "How results are measured"), shown beside our rows.
LITERATURE: list[dict[str, str]] = [
    {'source': 'this paper, simulation', 'method': 'basic map',
     'figure': 'trained after ~3000 babbling steps'},
    {'source': 'this paper, real SoftArm', 'method': 'basic map', 'figure': '12 % of workspace'},
    {'source': 'this paper, simulation (planar)', 'method': 'cerebellar, delta-hat 1 %',
     'figure': 'convergence within ~100 iterations; final error ~0.3 %'},
    {'source': 'Martinetz & Schulten 1990', 'method': 'hierarchical map (+ Jacobians)',
     'figure': '0.3 % of the robot size'},
    {'source': 'Hesselroth et al. 1994, real SoftArm', 'method': '200 neurons + Jacobians',
     'figure': '~1 px / ~3 mm after 200 learning steps'},
    {'source': 'Kuperstein 1988', 'method': 'adaptive sensory-motor map',
     'figure': '4 % of arm length'},
]


def reference_for(arm: str, method: str) -> str:
    """The literature figure a row should be read against."""
    if method == 'basic':
        return ('paper: 12 % (real SoftArm); Kuperstein 4 %' if arm == 'softarm'
                else 'paper: trained at ~3000 steps; Kuperstein 4 %')
    if method.startswith('llm'):
        return ('Hesselroth 1994: ~3 mm (real SoftArm)' if arm == 'softarm'
                else 'Martinetz & Schulten 1990: 0.3 %')
    return 'paper: <= ~100 it, ~0.3 % final (planar)'


def machine_info() -> dict[str, Any]:
    """CPU model, cores, load, Python and library versions of this run."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    versions = {'python': platform.python_version(), 'numpy': np.__version__}
    for mod in ('mujoco', 'cv2', 'minisom', 'matplotlib'):
        try:
            m = __import__(mod)
            versions[mod] = getattr(m, '__version__', '?')
        except ImportError:
            versions[mod] = 'missing'
    if versions.get('minisom') == '?':
        from importlib.metadata import PackageNotFoundError, version
        try:
            versions['minisom'] = version('MiniSom')
        except PackageNotFoundError:
            pass
    try:
        load = list(os.getloadavg())
    except OSError:
        load = []
    return {'cpu': cpu, 'cores': os.cpu_count(), 'system': platform.platform(),
            'load_average_at_start': load, 'versions': versions, 'git': _git_state()}


def _git_state() -> str:
    """The checkout's commit (and '+dirty' with uncommitted changes), '' outside git."""
    import subprocess
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], cwd=root, text=True,
                              capture_output=True, timeout=10).stdout.strip()
        dirty = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'],
                               cwd=root, text=True, capture_output=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return ''
    return head + ('+dirty' if dirty.strip() else '') if head else ''


def machine_line(machine: dict[str, Any]) -> str:
    v = machine['versions']
    load = machine.get('load_average_at_start') or []
    load_txt = f', load {load[0]:.1f} at start' if load else ''
    git = f"; code {machine['git']}" if machine.get('git') else ''
    return (f"{machine['cpu']}, {machine['cores']} cores{load_txt}; Python {v['python']}, "
            f"numpy {v['numpy']}, mujoco {v.get('mujoco')}, minisom {v.get('minisom')}{git}")


def finite_or_none(obj: Any) -> Any:
    """The results with every NaN / inf float replaced by None (valid JSON)."""
    if isinstance(obj, dict):
        return {str(k): finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_none(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.ndarray):
        return finite_or_none(obj.tolist())
    return obj


def write_atomic(path: Path, text: str | bytes) -> None:
    """A report file, whole or not at all."""
    if isinstance(text, str):
        atomic_write.write_text(path, text)
    else:
        atomic_write.write_bytes(path, text)


def write_json(path: Path, results: dict[str, Any]) -> None:
    write_atomic(path, json.dumps(finite_or_none(results), indent=1, allow_nan=False) + '\n')


# --- Markdown --------------------------------------------------------------------------------

def _fmt(v: Any, spec: str = '.3g') -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return '–'
    if isinstance(v, float):
        return format(v, spec)
    return str(v)


def md_table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '|'.join('---' for _ in header) + '|']
    lines += ['| ' + ' | '.join(_fmt(c) for c in row) + ' |' for row in rows]
    return '\n'.join(lines)


def _by_arm(entries: dict[str, Any]) -> list[tuple[str, Any]]:
    """'arm/vision' entries in arm order (planar, limb3d, softarm), projected first."""
    order = {'planar': 0, 'limb3d': 1, 'softarm': 2, 'projected': 0, 'rendered': 1}
    return sorted(entries.items(), key=lambda kv: tuple(order.get(p, 9)
                                                        for p in kv[0].split('/')))


def accuracy_table(results: dict[str, Any]) -> str:
    header = ['arm', 'vision', 'method', 'steps', 'targets', 'mean %', 'median %', 'p95 %',
              'mean mm', 'median mm', 'p95 mm', 'success', 'observed (psi = 1)',
              'practice it (median)', 'literature']
    rows = []
    for key, acc in _by_arm(results.get('accuracy', {})):
        arm, vision = key.split('/')
        for method, r in acc['rows'].items():
            success = r.get('success_rate', r.get('within_delta_hat'))
            its = r.get('median_iterations') if 'success_rate' in r else r.get('practice')
            observed = r.get('observed_success_rate')
            label = method
            if 'success_rate' in r:
                label = f"{method} (≤{r['max_iterations']} it)"
                if observed is None:    # a results file from before ground-truth success:
                    success, observed = None, success   # its success_rate was psi = 1
            rows.append([arm, vision, label, acc['steps'], r.get('scored'), r['mean_pct'],
                         r['median_pct'], r['p95_pct'], r['mean_mm'], r['median_mm'],
                         r['p95_mm'], None if success is None else f'{100 * success:.0f} %',
                         None if observed is None else f'{100 * observed:.0f} %',
                         its, reference_for(arm, method.split('/')[0])])
    note = ('Error: ground-truth |hand - target| in % of the workspace extent (largest side of '
            'the box of babbling hand positions) and in mm. Success: the share of all targets '
            'whose ground-truth error ends <= delta-hat = 1 % (cerebellar rows: within the '
            'iteration budget; a target not seen or not scored counts as failed). Observed: '
            'cerebellar rows, the practice\'s own psi = 1 (observed error <= delta-hat), which '
            'is not success. `llm+K`: local linear maps and K visually guided corrections.')
    return md_table(header, rows) + '\n\n' + note


def spread(stat: dict[str, Any] | None, spec: str = '.3g', scale: float = 1.0,
           unit: str = '') -> str:
    """'mean ± sd' of one aggregated statistic (`bench.seeds`), or '–'."""
    if not stat:
        return '–'
    text = format(scale * stat['mean'], spec)
    if stat.get('sd') is not None:
        text += ' ± ' + format(scale * stat['sd'], spec)
    return text + unit


def seeds_table(results: dict[str, Any]) -> str:
    """The figures over held-out seeds (`results['seeds']`), mean ± sample sd, per row."""
    agg = results.get('seeds')
    if not agg:
        return ''
    header = ['arm', 'vision', 'method', 'mean %', 'median %', 'p95 %', 'success',
              'observed (psi = 1)', 'practice it (median)', 'mean % per seed']
    rows = []
    for key, entry in _by_arm(agg['rows']):
        arm, vision = key.split('/')
        for method, r in entry.items():
            rows.append([arm, vision, method, spread(r.get('mean_pct')),
                         spread(r.get('median_pct')), spread(r.get('p95_pct')),
                         spread(r.get('success_rate'), '.0f', 100, ' %'),
                         spread(r.get('observed_success_rate'), '.0f', 100, ' %'),
                         spread(r.get('median_iterations'), '.3g'),
                         ', '.join(format(v, '.3g') for v in r['mean_pct']['values'])])
    runs = ', '.join(f"[seed {r['seed']}]({r['results']})" for r in agg.get('runs', []))
    missing = (f" Not in every run, so not aggregated: {', '.join(agg['missing'])}."
               if agg.get('missing') else '')
    return (md_table(header, rows) + f"\n\nMean ± sample standard deviation over the seeds "
            f"{', '.join(str(s) for s in agg['seeds'])}, one run each ({runs}); the other "
            f"tables of this report are the first seed's.{missing}")


def continued_table(results: dict[str, Any]) -> str:
    rows = []
    for key, acc in _by_arm(results.get('accuracy', {})):
        arm, vision = key.split('/')
        for method, r in acc['rows'].items():
            if 'continued_delta_hat' in r:
                success = r['continued_success_rate']
                observed = r.get('continued_observed_success_rate')
                if 'continued_observed_success_rate' not in r:   # older file: psi = 1
                    success, observed = None, success
                rows.append([arm, vision, method, f"{100 * r['continued_delta_hat']:.2g} %",
                             None if success is None else f'{100 * success:.0f} %',
                             None if observed is None else f'{100 * observed:.0f} %',
                             r['continued_median_iterations'], r['continued_mean_pct'],
                             r['continued_median_pct'], r['continued_mean_mm']])
    if not rows:
        return '(continued practice not run at these sizes)'
    return md_table(['arm', 'vision', 'variant', 'delta-hat', 'success (ground truth)',
                     'observed (psi = 1)', 'median it', 'mean %', 'median %', 'mean mm'],
                    rows)


def curve_table(results: dict[str, Any]) -> str:
    curves = results.get('learning_curves', {})
    steps = sorted({s for c in curves.values() for s in c['steps']})
    header = ['arm', 'vision', 'map'] + [str(s) for s in steps]
    rows = []
    for key, c in _by_arm(curves):
        arm, vision = key.split('/')
        for name in ('basic', 'llm'):
            by_step = dict(zip(c['steps'], c[f'{name}_mean_pct']))
            rows.append([arm, vision, name] + [by_step.get(s) for s in steps])
    return md_table(header, rows) + '\n\nMean reach error (% of workspace) after n babbling steps.'


def corrections_table(results: dict[str, Any]) -> str:
    entries = [(key, e['correction_curve']) for key, e in _by_arm(results.get('accuracy', {}))
               if 'correction_curve' in e]
    if not entries:
        return ''
    ks = sorted({k for _, c in entries for k in c['k']})
    rows = []
    for key, c in entries:
        arm, vision = key.split('/')
        for stat in ('mean', 'p95'):
            by_k = dict(zip(c['k'], c[f'{stat}_pct']))
            rows.append([arm, vision, stat] + [by_k.get(k) for k in ks])
    return ('## Visually guided corrections\n\n'
            + md_table(['arm', 'vision', '%'] + [f'K={k}' for k in ks], rows)
            + '\n\nGround-truth reach error (% of workspace) with local linear maps after K '
              'visually guided corrections (the correction chain alone: no tolerance, no '
              'return to the best command; the accuracy table\'s llm+K rows are the reach as '
              'configured).')


def compute_tables(results: dict[str, Any]) -> str:
    c = results.get('compute', {})
    parts = []
    if c.get('throughput'):
        parts.append('### Map training throughput, ours vs MiniSom (same data, same run)\n\n' +
                     md_table(['neurons', 'ours updates/CPU s', 'minisom updates/CPU s',
                               'ratio (CPU)', 'ratio (wall)', 'ratio, ours untruncated (CPU)',
                               'QE ours', 'QE minisom'],
                              [[r['neurons'], r['ours_updates_per_s'],
                                r['minisom_updates_per_s'], f"{r['speedup']:.2f}x",
                                _fmt(r.get('speedup_wall'), '.2f') + 'x',
                                _fmt(r.get('speedup_untruncated'), '.2f') + 'x',
                                r['qe_ours'], r['qe_minisom']] for r in c['throughput']]) +
                     '\n\nRatio > 1: ours is faster. Same babbling data (planar), lattice, '
                     'update order, Gaussian neighbourhood and exponential schedules '
                     '(`bench_sofm`); ours also learns V (eq. 4) in every update. Our update '
                     'touches only the lattice window where h > 1e-20 (about 9.6 sigma; '
                     'beyond it the update is below a double\'s rounding, so the window\'s '
                     'result equals the full update), MiniSom every neuron: that saving grows '
                     'with the lattice, and the untruncated column times our full update. QE: '
                     'quantization error of the trained weights (they learned alike).')
    if c.get('throughput') and 'susi_updates_per_s' in c['throughput'][0]:
        parts.append('### Map training throughput, ours vs SuSi (same data, same run)\n\n' +
                     md_table(['neurons', 'ours updates/CPU s', 'susi updates/CPU s',
                               'ratio (CPU)', 'ratio, ours untruncated (CPU)', 'QE ours',
                               'QE susi'],
                              [[r['neurons'], r['ours_updates_per_s'], r['susi_updates_per_s'],
                                f"{r['speedup_susi']:.2f}x",
                                f"{r['speedup_susi_untruncated']:.2f}x", r['qe_ours'],
                                r['qe_susi']] for r in c['throughput']]) +
                     '\n\nSuSi (`susi`), the faster of the online SOM libraries tried '
                     '(sklearn-som, SuSi), runs its own online step (`get_bmu`, '
                     'pseudo-Gaussian neighbourhood, `modify_weight_matrix_online`) on the '
                     'same samples in the same order with the same schedules, one sample per '
                     'update, every neuron updated (`bench_sofm.time_susi`).')
    if c.get('winner'):
        parts.append('### Winner search per query\n\n' +
                     md_table(['neurons', 'ours CPU µs (U)', 'ours CPU µs (reach, r only)',
                               'minisom CPU µs', 'ratio'],
                              [[r['neurons'], r['ours_us'], r['ours_reach_us'], r['minisom_us'],
                                f"{r['minisom_us'] / r['ours_us']:.2f}x"] for r in c['winner']]))
    if c.get('input_dim'):
        parts.append('### Cost against input dimension n_u '
                     f"({c['input_dim'][0]['neurons']} neurons)\n\n" +
                     md_table(['n_u', 'ours µs/update', 'minisom µs/update', 'ours winner µs',
                               'minisom winner µs'],
                              [[r['input_dim'], r['ours_us_per_update'],
                                r['minisom_us_per_update'], r['ours_winner_us'],
                                r['minisom_winner_us']] for r in c['input_dim']]))
    if c.get('detector'):
        parts.append('### Detector per frame (frames rendered by the simulator)\n\n' +
                     md_table(['arm', 'cameras', 'frame', 'detect ms (median)', 'detect ms p95',
                               'detect CPU ms', 'markers/frame', 'render ms/frame',
                               'detect / render'],
                              [[r['arm'], r['cameras'], f"{r['width']}x{r['height']}",
                                r['detect_ms_median'], r['detect_ms_p95'],
                                r.get('detect_cpu_ms_median'), r.get('markers_per_frame'),
                                r['render_ms_per_frame'], f"{r['detect_over_render']:.2f}"]
                               for r in c['detector']]) +
                     '\n\nTimed by `bench_detector.time_detection` (configured centroid, one '
                     'OpenCV thread); `python -m softarm_control.bench.detector` compares every '
                     'variant and the detector node over DDS.')
    if c.get('cameras'):
        parts.append('### Rendered observation (render + detect) against camera frames\n\n' +
                     md_table(['arm', 'camera frames', 'CPU ms per observation', 'wall ms'],
                              [[r['arm'], r['camera_frames'], r['ms_per_observation'],
                                r.get('wall_ms_per_observation')] for r in c['cameras']]))
    lat = c.get('latency')
    if lat:
        if lat.get('available'):
            rows = [[k, v.get('n'), v.get('p50_ms'), v.get('p99_ms'), v.get('max_ms')]
                    for k, v in lat['stages'].items()]
            parts.append('### Node-graph latency over DDS (image stamp -> message received)\n\n'
                         + md_table(['to', 'samples', 'p50 ms', 'p99 ms', 'max ms'], rows)
                         + f"\n\n{lat.get('note', '')}")
        else:
            parts.append('### Node-graph latency over DDS\n\nNot measured: '
                         f"{lat.get('reason')}")
    if c.get('graph'):
        parts.append(graph_tables(c['graph']))
    return '\n\n'.join(parts)


def graph_tables(g: dict[str, Any]) -> str:
    """The graph-throughput section: both rates, the per-step split, CPU per node."""
    title = '### Babbling through the node graph against in-process'
    if not g.get('available'):
        return f"{title}\n\nNot measured: {g.get('reason')}"
    ip = g['inprocess']
    rates = md_table(['babbling', 'steps', 'wall s', 'steps/s'],
                     [[f"graph ({g['arm']}, every node its own process, speed_factor 0)",
                       g['steps'], g['wall_s'], g['steps_per_s']],
                      [f"in-process, rendered vision ({g['arm']})", ip['steps'], ip['wall_s'],
                       ip['steps_per_s']],
                      ['ratio graph / in-process', '', '', g['ratio']]])
    split = md_table(['per graph step', 'wall ms'], [[k, v] for k, v in g['per_step_ms'].items()])
    cpu = md_table(['node', 'CPU % babbling', f"CPU % idle ({g['idle_s']:.0f} s)"],
                   [[n, g['cpu_pct_babbling'].get(n), g['cpu_pct_idle'].get(n)]
                    for n in g['nodes']])
    return (f'{title}\n\n{rates}\n\n{split}\n\n{cpu}\n\nPhysics and render from the '
            "simulator's diagnostics, map update from sofm_controller's log, detection timed "
            'in-process on frames of the arm (every camera once per step: the capture); '
            'transport and the rest is the remainder (DDS hops, serialization, callbacks). '
            'CPU: user + system per wall second of each node process (psutil); idle = '
            'babbling off, the simulator rendering its periodic frames at rest.')


def scaling_table(results: dict[str, Any]) -> str:
    rows = [[s['cost'], s['against'], s['range'], s['exponent']]
            for s in results.get('scaling', [])]
    return (md_table(['cost', 'against', 'range', 'fitted exponent b (cost ~ size^b)'], rows) +
            '\n\nb from least squares on log(cost) vs log(size).')


def literature_table() -> str:
    return md_table(['source', 'method', 'figure'],
                    [[r['source'], r['method'], r['figure']] for r in LITERATURE])


def main_table(results: dict[str, Any]) -> str:
    """The README's table: accuracy with the machine and the date."""
    missing = [x for x in results.get('sections_planned', [])
               if x.startswith('accuracy') and x not in results.get('sections_done', [])]
    partial = f"\n\nNot measured in this run: {', '.join(missing)}." if missing else ''
    seeds = seeds_table(results)
    over = (f"## Reach accuracy over seeds {', '.join(str(s) for s in results['seeds']['seeds'])}"
            f" ({results['mode']} sizes, {results['date']})\n\n{seeds}\n\n" if seeds else '')
    return (over + f"## Reach accuracy ({results['mode']} sizes, seed {results['seed']}, "
            f"{results['date']})\n\n{accuracy_table(results)}{partial}\n\n"
            f"Machine: {machine_line(results['machine'])}.\n")


def wall_table(results: dict[str, Any]) -> str:
    wall, cpu = results.get('wall_s', {}), results.get('cpu_s', {})
    sections = [k for k in wall if k != 'total']
    rows = [[k, wall[k], cpu.get(k)] for k in sections]
    if results.get('merged_runs'):      # runs side by side: their totals do not add up
        rows.append(['sum of sections', sum(wall[k] for k in sections),
                     sum(cpu.get(k, 0.0) for k in sections)])
    elif 'total' in wall:
        rows.append(['total', wall['total'], cpu.get('total')])
    # idle-machine estimate: CPU time of the compute-bound sections, wall of the real-time one
    estimate = sum(wall[k] if k in ('latency', 'graph') else cpu.get(k, wall[k])
                   for k in sections)
    m = results['machine']
    load = f"load average {m.get('load_average_at_start', ['?'])[0]:.1f} at start"
    if m.get('load_average_at_end'):
        load += f", {m['load_average_at_end'][0]:.1f} at end"
    merged = ''.join(
        f"\n\nMerged from another run (`{r['command']}`, {r['wall_total_s']:.0f} s wall, "
        f"{r['cpu_total_s']:.0f} s CPU): {', '.join(r['sections']) or 'nothing'}."
        for r in results.get('merged_runs', []))
    return (md_table(['section', 'wall s', 'CPU s (this process)'], rows) + merged +
            f'\n\nThe machine was shared ({load}, {m["cores"]} cores; the run was niced). The '
            'work is single-threaded, so its CPU time is close to the wall time it would take '
            'on an idle machine; the latency section waits on a real-time graph (its nodes\' '
            'CPU is not counted), so its wall time is fixed by the measurement. Estimated wall '
            f'time on an idle machine: {estimate:.0f} s ({estimate / 60:.1f} min).')


def report_markdown(results: dict[str, Any], plots: list[str]) -> str:
    wall = results.get('wall_s', {})
    missing = [x for x in results.get('sections_planned', [])
               if x not in results.get('sections_done', [])]
    partial = (f"**Partial run: not measured (yet): {', '.join(missing)}.**"
               if missing else '')
    notes = '\n'.join(f'- {n}' for n in results.get('notes', []))
    parts = [f"# softarm_control benchmark, {results['date']} ({results['mode']} sizes)",
             partial, notes,
             f"Machine: {machine_line(results['machine'])}. " + (
                 f"Sections from {1 + len(results['merged_runs'])} runs (see the wall-time "
                 f"table); first run: `{results['command']}`." if results.get('merged_runs')
                 else f"Total wall time {wall.get('total', float('nan')):.0f} s. "
                      f"Command: `{results['command']}`."),
             main_table(results).split('\n', 2)[2],
             '## Literature', literature_table(),
             '## Continued practice (the paper\'s final-error figure)', continued_table(results),
             '## Learning curves', curve_table(results),
             corrections_table(results),
             '## Compute (side by side in one run; ratios are what to compare)',
             compute_tables(results),
             '## Scaling', scaling_table(results),
             '## Wall time per section',
             wall_table(results),
             '## Plots', '\n'.join(f'![{p}]({p})' for p in plots),
             '## Sizes', '```json\n' + json.dumps(finite_or_none(results['sizes']), indent=1)
             + '\n```']
    return '\n\n'.join(p for p in parts if p) + '\n'


# --- plots -----------------------------------------------------------------------------------

def _figure(title: str, machine: dict[str, Any], ncols: int):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, ncols, figsize=(5.2 * ncols, 4.2), squeeze=False)
    fig.suptitle(title)
    fig.text(0.5, 0.01, machine_line(machine), ha='center', fontsize=7, color='0.3')
    return plt, fig, axes[0]


def _loglog(ax, xlabel: str, ylabel: str, logy: bool = True) -> None:
    """Log axes with plain numbers on the ticks (not 10^k notation), grid, legend."""
    from matplotlib.ticker import FuncFormatter
    plain = FuncFormatter(lambda v, _pos: f'{v:g}')
    ax.set_xscale('log')
    ax.xaxis.set_major_formatter(plain)
    ax.xaxis.set_minor_formatter(FuncFormatter(lambda v, _pos: ''))
    if logy:
        ax.set_yscale('log')
        ax.yaxis.set_major_formatter(plain)
        ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _pos: ''))
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=7)
    ax.grid(True, which='both', alpha=0.3)


def _save(plt, fig, path: Path) -> None:
    import io
    fig.tight_layout(rect=(0, 0.04, 1, 0.95))
    buf = io.BytesIO()
    fig.savefig(buf, format='png', dpi=90)
    plt.close(fig)
    write_atomic(path, buf.getvalue())


def plot_learning_curves(results: dict[str, Any], path: Path) -> None:
    curves = results['learning_curves']
    arms = sorted({k.split('/')[0] for k in curves}, key=ARMS.index)
    plt, fig, axes = _figure('Reach error against babbling steps', results['machine'],
                             max(1, len(arms)))
    for ax, arm in zip(axes, arms):
        for key, c in curves.items():
            if key.split('/')[0] != arm:
                continue
            vision = key.split('/')[1]
            style = '-' if vision == 'projected' else '--'
            ax.plot(c['steps'], c['basic_mean_pct'], style + 'o', color='C0',
                    label=f'basic map ({vision})')
            ax.plot(c['steps'], c['llm_mean_pct'], style + 's', color='C1',
                    label=f'local linear maps ({vision})')
        if arm == 'softarm':
            ax.axhline(12.0, color='0.5', ls=':', label='paper: 12 % real SoftArm')
        ax.axhline(4.0, color='C3', ls=':', lw=0.8, label='Kuperstein 1988: 4 %')
        ax.axvline(3000, color='0.7', lw=0.8)
        ax.set_title(arm)
        _loglog(ax, 'babbling steps', 'mean reach error, % of workspace')
    _save(plt, fig, path)


def plot_throughput(results: dict[str, Any], path: Path) -> None:
    c = results['compute']
    plt, fig, axes = _figure('Map training and winner search: ours vs MiniSom (same run)',
                             results['machine'], 2)
    t = c['throughput']
    n = [r['neurons'] for r in t]
    axes[0].plot(n, [r['ours_updates_per_s'] for r in t], 'o-', label='ours (w and V, eq. 4)')
    axes[0].plot(n, [r['minisom_updates_per_s'] for r in t], 's-', label='MiniSom (w only)')
    w = c.get('winner') or []
    axes[1].plot([r['neurons'] for r in w], [r['ours_us'] for r in w], 'o-', label='ours, U')
    axes[1].plot([r['neurons'] for r in w], [r['ours_reach_us'] for r in w], '^-',
                 label='ours, reach (r only)')
    axes[1].plot([r['neurons'] for r in w], [r['minisom_us'] for r in w], 's-', label='MiniSom')
    _loglog(axes[0], 'neurons', 'training updates per CPU second')
    _loglog(axes[1], 'neurons', 'CPU µs per winner query')
    _save(plt, fig, path)


def plot_scaling(results: dict[str, Any], path: Path) -> None:
    c = results['compute']
    fits = {(s['cost'], s['against']): s['exponent'] for s in results.get('scaling', [])}

    def lbl(name, cost, against):
        b = fits.get((cost, against))
        return f'{name} (b={b:.2f})' if b is not None and math.isfinite(b) else name

    plt, fig, axes = _figure('Scaling (log-log; b = fitted exponent)', results['machine'], 3)
    t = c['throughput']
    n = [r['neurons'] for r in t]
    axes[0].plot(n, [r['ours_us_per_update'] for r in t], 'o-',
                 label=lbl('ours train', 'ours training µs/update', 'neurons'))
    axes[0].plot(n, [r['minisom_us_per_update'] for r in t], 's-',
                 label=lbl('MiniSom train', 'minisom training µs/update', 'neurons'))
    w = c.get('winner') or []
    axes[0].plot([r['neurons'] for r in w], [r['ours_us'] for r in w], '^--',
                 label=lbl('ours winner', 'ours winner µs', 'neurons'))
    _loglog(axes[0], 'neurons', 'CPU µs')
    d = c.get('input_dim') or []
    axes[1].plot([r['input_dim'] for r in d], [r['ours_us_per_update'] for r in d], 'o-',
                 label=lbl('ours train', 'ours training µs/update', 'input dimension'))
    axes[1].plot([r['input_dim'] for r in d], [r['minisom_us_per_update'] for r in d], 's-',
                 label=lbl('MiniSom train', 'minisom training µs/update', 'input dimension'))
    axes[1].plot([r['input_dim'] for r in d], [r['ours_winner_us'] for r in d], '^--',
                 label=lbl('ours winner', 'ours winner µs', 'input dimension'))
    _loglog(axes[1], 'input dimension n_u', 'CPU µs')
    cams = c.get('cameras') or []
    axes[2].plot([r['camera_frames'] for r in cams], [r['ms_per_observation'] for r in cams],
                 'o-', label=lbl('render + detect', 'rendered observation ms', 'camera frames'))
    _loglog(axes[2], 'camera frames per observation', 'CPU ms per observation')
    _save(plt, fig, path)


def write_outputs(out_dir: Path, results: dict[str, Any], plots: bool = True) -> list[Path]:
    """results.json, report.md and (plots) the plots in out_dir; returns the files written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    drawn = []
    has_compute = bool(results.get('compute', {}).get('throughput'))
    for name, fn, ok in (('learning_curves.png', plot_learning_curves,
                          bool(results.get('learning_curves'))),
                         ('throughput.png', plot_throughput, has_compute),
                         ('scaling.png', plot_scaling, has_compute)):
        if ok and plots:
            fn(results, out_dir / name)
            drawn.append(name)
    write_json(out_dir / 'results.json', results)
    write_atomic(out_dir / 'report.md', report_markdown(results, drawn))
    return [out_dir / 'results.json', out_dir / 'report.md', *(out_dir / p for p in drawn)]
