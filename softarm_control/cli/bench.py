"""`softarm bench`: the benchmark report, reproducibly, in one command.

    softarm bench [--quick] [--out DIR] [--arms planar limb3d softarm] [--skip SECTION ...]

Sections (fixed seeds and sizes; `--quick` shrinks every size, a smoke run;
every run's wall and CPU time per section are in its results.json, `wall_s` and `cpu_s`):
- accuracy: per arm and vision mode (projected, rendered), the basic map, local linear maps
  (+ K corrections) and each cerebellar variant: reach error mean / median / p95 in % of the
  workspace and mm, success rate, practice iterations, beside the literature's figures;
- curves: error against babbling steps (one babbling run replayed into maps of each length);
- compute: map training throughput ours vs MiniSom, winner search, input dimension, detector
  ms per frame, rendered observation against cameras, node-graph latency over DDS;
- graph: babbling steps/s through the node graph (every node its own process, rendered
  cameras, the detector) beside the same babbling in-process with rendered vision, the
  per-step wall time split, the CPU share of every node babbling and idle;
- scaling: the fitted exponent of each cost against neurons, input dimension and cameras.

Writes `<out>/results.json`, `<out>/report.md` and PNG plots (default out:
bench/results/<UTC date>/) and `bench/results/latest.md` (the main table) unless --out is
given. Progress goes to stderr; the tables to stdout.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import os
import shlex
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from softarm_core.arms import ARMS
from softarm_core.config import ConfigError

SECTIONS = ('accuracy', 'compute', 'latency', 'graph')
VISIONS = ('projected', 'rendered')


@dataclass
class VisionSizes:
    """Sizes of the accuracy runs of one vision mode."""

    record_steps: dict[str, int]   # per arm, babbling recorded once; maps replay a prefix
    accuracy_steps: int            # the map of the accuracy table (the paper's ~3000)
    curve_steps: list[int]         # those <= the arm's record_steps
    targets: int                   # map rows
    curve_targets: int
    corrections: int               # llm + K visually guided corrections
    cerebellar_targets: dict[str, int]
    max_iterations: dict[str, int]
    final_delta_hat: dict[str, float]   # continued practice (0 = skip)
    final_iterations: int
    all_variants: bool             # False: the config's variant and the best projected one
    curve_corrections: int = 10    # the error after K = 0 .. this many corrections (0 = skip)


@dataclass
class Sizes:
    mode: str
    seed: int
    projected: VisionSizes
    rendered: VisionSizes
    neurons: list[int]
    throughput_steps: int
    repeats: int
    winner_queries: int
    input_dims: list[int]
    input_dim_neurons: int
    input_dim_steps: int
    detector_frames: int
    detector_repeat: int
    render_seconds: float
    camera_counts: list[int]
    camera_observations: int
    latency_arm: str
    latency_moves: int
    latency_babble_steps: int
    graph_arm: str
    graph_steps: int
    graph_idle_s: float
    extra: dict[str, Any] = field(default_factory=dict)


def per_arm(planar: Any, limb3d: Any, softarm: Any) -> dict[str, Any]:
    """{arm: value} in `ARMS` order."""
    return dict(zip(ARMS, (planar, limb3d, softarm), strict=True))


def default_sizes(seed: int = 1) -> Sizes:
    return Sizes(
        mode='default', seed=seed,
        # the SoftArm's muscles settle ~15x slower than the servo arms: its curve stops at
        # 3000 steps to fit 30 minutes (`--arms softarm` alone has room for more)
        projected=VisionSizes(
            record_steps=per_arm(10000, 10000, 3000), accuracy_steps=3000,
            curve_steps=[100, 300, 1000, 3000, 10000], targets=100, curve_targets=50,
            corrections=3, cerebellar_targets=per_arm(40, 20, 8),
            max_iterations=per_arm(100, 100, 40), final_delta_hat=per_arm(0.003, 0.0, 0.0),
            final_iterations=50, all_variants=True),
        # rendering is the cost: fewer steps and targets
        rendered=VisionSizes(
            record_steps=per_arm(1000, 500, 500), accuracy_steps=1000,
            curve_steps=[100, 300, 500, 1000], targets=30, curve_targets=20, corrections=3,
            cerebellar_targets=per_arm(5, 4, 4), max_iterations=per_arm(15, 15, 15),
            final_delta_hat=per_arm(0.0, 0.0, 0.0), final_iterations=0, all_variants=False),
        neurons=[100, 400, 1024, 2500, 10000], throughput_steps=2000, repeats=2,
        winner_queries=2000, input_dims=[4, 8, 16, 32, 64], input_dim_neurons=1024,
        input_dim_steps=1000, detector_frames=12, detector_repeat=5, render_seconds=2.0,
        camera_counts=[1, 2, 3, 4], camera_observations=10, latency_arm='planar',
        latency_moves=15, latency_babble_steps=1500, graph_arm='planar', graph_steps=500,
        graph_idle_s=10.0)


def quick_sizes(seed: int = 1) -> Sizes:
    return Sizes(
        mode='quick', seed=seed,
        # planar's projected babbling costs ~1 ms a step: 2000 steps give a map good enough
        # for test_bench_cli's regression band to catch a learner that learns less
        projected=VisionSizes(
            record_steps=per_arm(2000, 300, 150), accuracy_steps=2000,
            curve_steps=[50, 150, 300, 2000], targets=20, curve_targets=4, corrections=3,
            cerebellar_targets=per_arm(3, 2, 2),
            max_iterations=per_arm(5, 3, 3), final_delta_hat=per_arm(0.003, 0.0, 0.0),
            final_iterations=3, all_variants=True, curve_corrections=2),
        rendered=VisionSizes(
            record_steps=per_arm(50, 40, 40), accuracy_steps=50, curve_steps=[20, 40, 50],
            targets=3, curve_targets=2, corrections=1, cerebellar_targets=per_arm(1, 1, 1),
            max_iterations=per_arm(2, 2, 2), final_delta_hat=per_arm(0.0, 0.0, 0.0),
            final_iterations=0, all_variants=False, curve_corrections=1),
        neurons=[100, 400, 1024], throughput_steps=200, repeats=1, winner_queries=200,
        input_dims=[4, 8, 16], input_dim_neurons=100, input_dim_steps=100, detector_frames=2,
        detector_repeat=1, render_seconds=0.3, camera_counts=[1, 2], camera_observations=2,
        latency_arm='planar', latency_moves=2, latency_babble_steps=200, graph_arm='planar',
        graph_steps=40, graph_idle_s=3.0)


def cpu_seconds() -> float:
    """CPU time of this process and its waited-for children (user + system), s."""
    import resource
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


class Log:
    """Section progress lines on stderr with the elapsed time."""

    def __init__(self, enabled: bool = True) -> None:
        self.start = time.monotonic()
        self.enabled = enabled

    def __call__(self, text: str) -> None:
        if self.enabled:
            print(f'[bench {time.monotonic() - self.start:7.1f} s] {text}', file=sys.stderr,
                  flush=True)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--quick', action='store_true', help='small sizes (a smoke run)')
    parser.add_argument('--out', type=Path, default=None,
                        help='output directory (default bench/results/<UTC date>/)')
    parser.add_argument('--arms', nargs='+', choices=ARMS, default=list(ARMS))
    parser.add_argument('--vision', nargs='+', choices=VISIONS, default=list(VISIONS))
    parser.add_argument('--skip', nargs='+', choices=SECTIONS, default=[],
                        help='sections not to run')
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--seeds', type=int, nargs='+', default=None, metavar='SEED',
                        help='one run per seed (the first runs every section, the others the '
                             'accuracy sections), each in <out>/seed-<SEED>/, and the figures '
                             'over them (mean, spread) in <out>: the held-out seeds 10 11 12')
    parser.add_argument('--note', action='append', default=[], metavar='TEXT',
                        help='with --from-json: a note for the report (repeatable)')
    parser.add_argument('--cerebellar-targets', type=int, default=None, metavar='N',
                        help='override: practice targets per arm (every vision mode)')
    parser.add_argument('--max-iterations', type=int, default=None, metavar='N',
                        help='override: practice movements per target (every arm)')
    parser.add_argument('--quiet', action='store_true', help='no progress on stderr')
    parser.add_argument('--from-json', type=Path, nargs='+', default=None,
                        metavar='RESULTS_JSON',
                        help='measure nothing: write report.md, plots (and latest.md) again '
                             'from a results.json, next to it unless --out is given; more '
                             'files add (or replace) the sections they completed: runs of '
                             'other sections with the same sizes, e.g. in parallel')


# --- accuracy and learning curves ------------------------------------------------------------

def run_accuracy(arm: str, vision: str, vs: VisionSizes, seed: int, best_variant: str | None,
                 log: Log, progress: bool) -> tuple[dict[str, Any], dict[str, Any]]:
    """(accuracy entry, learning-curve entry) of one arm and vision mode."""
    from softarm_control.bench import accuracy as ba
    from softarm_control.experiment.scoring import make_test_targets
    from softarm_control.learning.cerebellum import VARIANT_NAMES
    from softarm_control.params.cerebellar_corrector import load_corrector_config

    record_steps = vs.record_steps[arm]
    accuracy_steps = min(vs.accuracy_steps, record_steps)
    curve_steps = [n for n in vs.curve_steps if n <= record_steps]
    args = ba.experiment_args(arm, vision, seed, accuracy_steps, vs.targets)
    ctx = experiment_context(args)
    n_targets = max(vs.targets, vs.curve_targets, max(vs.cerebellar_targets.values()))
    targets = make_test_targets(ctx.scratch_arm, n_targets, ctx.rngs['targets'])
    log(f'{arm}/{vision}: babbling {record_steps} steps (recorded once)')
    t0 = time.monotonic()
    rec = ba.record_babbling(ctx, record_steps, progress)
    babble_s = time.monotonic() - t0
    delta_hat = load_corrector_config(arm).cerebellum.delta_hat

    curve = {'steps': [], 'basic_mean_pct': [], 'llm_mean_pct': [], 'basic_median_pct': [],
             'llm_median_pct': [], 'targets': vs.curve_targets}
    for steps in curve_steps:
        smap, extent_m, _ = ba.train_on_prefix(ctx, rec, steps)
        log(f'{arm}/{vision}: learning curve at {steps} steps')
        for name, m in (('basic', ba.basic_view(smap)), ('llm', smap)):
            e = ba.score_map(ctx, m, targets[:vs.curve_targets], extent_m, 0,
                             f'{arm} {name} @{steps}', progress)
            row = ba.error_row(e, extent_m, delta_hat)
            curve[f'{name}_mean_pct'].append(row['mean_pct'])
            curve[f'{name}_median_pct'].append(row['median_pct'])
        curve['steps'].append(steps)

    smap, extent_m, extent_px = ba.train_on_prefix(ctx, rec, accuracy_steps)
    rows: dict[str, dict[str, Any]] = {}
    for name, m, k in (('basic', ba.basic_view(smap), 0), ('llm', smap, 0),
                       (f'llm+{vs.corrections}', smap, vs.corrections)):
        log(f'{arm}/{vision}: reaching {vs.targets} targets, {name}')
        e = ba.score_map(ctx, m, targets[:vs.targets], extent_m, k, f'{arm} {name}', progress)
        rows[name] = ba.error_row(e, extent_m, delta_hat)
    corrections = None
    if vs.curve_corrections:
        log(f'{arm}/{vision}: error after K = 0..{vs.curve_corrections} corrections')
        corrections = ba.correction_curve(ctx, smap, targets[:vs.targets], extent_m,
                                          vs.curve_corrections, progress)
    if vs.all_variants:
        variants = list(VARIANT_NAMES)
    else:
        default = load_corrector_config(arm).cerebellum.variant
        variants = list(dict.fromkeys([default] + ([best_variant] if best_variant else [])))
    csizes = ba.CerebellarSizes(variants, vs.cerebellar_targets[arm], vs.max_iterations[arm],
                                vs.final_delta_hat[arm], vs.final_iterations or 1)
    log(f'{arm}/{vision}: cerebellar practice, {len(variants)} variant(s), '
        f'{csizes.targets} targets, <= {csizes.max_iterations} iterations')
    t1 = time.monotonic()
    hands_r = ba.observed_hands(rec, accuracy_steps)
    for variant, row in ba.cerebellar_rows(ctx, smap, targets, extent_m, hands_r, csizes,
                                           seed, progress).items():
        rows[f'cerebellar/{variant}'] = row
    entry = {'steps': accuracy_steps, 'recorded_steps': record_steps,
             'updates': int(np.searchsorted(np.asarray(rec.samples.step), accuracy_steps)),
             'neurons': smap.n_neurons, 'lattice': list(smap.shape),
             'workspace_extent_m': extent_m, 'workspace_extent_px': extent_px,
             'babble_s': babble_s, 'babble_ms_per_step': 1e3 * babble_s / record_steps,
             'cerebellar_s': time.monotonic() - t1, 'rows': rows,
             'default_variant': load_corrector_config(arm).cerebellum.variant,
             'keep_best': ctx.config.correction_keep_best,
             'secant': ctx.config.correction_secant}
    if corrections is not None:
        entry['correction_curve'] = corrections
    return entry, curve


def experiment_context(args: argparse.Namespace):
    from softarm_control.cli.experiment import make_context
    return make_context(args)


def best_variant_of(entry: dict[str, Any]) -> str | None:
    cer = {k.split('/', 1)[1]: r for k, r in entry['rows'].items() if k.startswith('cerebellar/')}
    if not cer:
        return None
    return max(cer, key=lambda v: (cer[v]['success_rate'], -np.nan_to_num(cer[v]['mean_pct'],
                                                                          nan=1e9)))


# --- compute and scaling ---------------------------------------------------------------------

def run_compute(sizes: Sizes, arms: list[str], log: Log, progress: bool) -> dict[str, Any]:
    from softarm_control.bench import compute as bc
    out: dict[str, Any] = {}
    log(f'compute: training throughput ours vs MiniSom, {sizes.neurons} neurons')
    out['throughput'] = bc.training_throughput(sizes.neurons, sizes.throughput_steps,
                                               sizes.repeats, sizes.seed, progress)
    log('compute: winner search')
    out['winner'] = bc.winner_search(sizes.neurons, sizes.winner_queries, sizes.repeats,
                                     sizes.seed, progress)
    log(f'compute: input dimension {sizes.input_dims}')
    out['input_dim'] = bc.input_dimension(sizes.input_dims, sizes.input_dim_neurons,
                                          sizes.input_dim_steps, sizes.repeats, sizes.seed,
                                          progress)
    log('compute: detector per frame')
    out['detector'] = bc.detector_costs(arms, sizes.detector_frames, sizes.render_seconds,
                                        progress, repeat=sizes.detector_repeat)
    cam_arm = 'softarm' if 'softarm' in arms else arms[0]
    log(f'compute: rendered observation against cameras ({cam_arm})')
    out['cameras'] = bc.observation_vs_cameras(cam_arm, sizes.camera_counts,
                                               sizes.camera_observations, progress)
    return out


def scaling_fits(compute: dict[str, Any]) -> list[dict[str, Any]]:
    from softarm_control.bench.compute import loglog_exponent
    fits = []

    def add(cost: str, against: str, rows: list[dict], xkey: str, ykey: str) -> None:
        if not rows:
            return
        x = [r[xkey] for r in rows]
        fits.append({'cost': cost, 'against': against, 'range': f'{min(x)}..{max(x)}',
                     'exponent': loglog_exponent(x, [r[ykey] for r in rows])})

    t, w, d = compute.get('throughput', []), compute.get('winner', []), compute.get('input_dim', [])
    add('ours training µs/update', 'neurons', t, 'neurons', 'ours_us_per_update')
    add('minisom training µs/update', 'neurons', t, 'neurons', 'minisom_us_per_update')
    add('ours winner µs', 'neurons', w, 'neurons', 'ours_us')
    add('ours reach winner µs', 'neurons', w, 'neurons', 'ours_reach_us')
    add('minisom winner µs', 'neurons', w, 'neurons', 'minisom_us')
    add('ours training µs/update', 'input dimension', d, 'input_dim', 'ours_us_per_update')
    add('minisom training µs/update', 'input dimension', d, 'input_dim', 'minisom_us_per_update')
    add('ours winner µs', 'input dimension', d, 'input_dim', 'ours_winner_us')
    add('minisom winner µs', 'input dimension', d, 'input_dim', 'minisom_winner_us')
    add('rendered observation ms', 'camera frames', compute.get('cameras', []), 'camera_frames',
        'ms_per_observation')
    return fits


# --- the command -----------------------------------------------------------------------------

def _compute_section(results, sizes: Sizes, args, log: Log, progress: bool) -> None:
    kept = {k: v for k, v in results['compute'].items() if k in ('latency', 'graph')}
    results['compute'] = run_compute(sizes, list(args.arms), log, progress)
    results['compute'].update(kept)
    results['scaling'] = scaling_fits(results['compute'])


def _latency_section(results, sizes: Sizes, log: Log) -> None:
    from softarm_control.bench.latency import measure_latency
    log(f'latency: the node graph on {sizes.latency_arm} over DDS')
    results['compute']['latency'] = measure_latency(
        sizes.latency_arm, sizes.latency_moves, sizes.latency_babble_steps, sizes.seed, log)


def _graph_section(results, sizes: Sizes, log: Log) -> None:
    from softarm_control.bench.graph import measure_graph
    results['compute']['graph'] = measure_graph(sizes.graph_arm, sizes.graph_steps, sizes.seed,
                                                log, idle_s=sizes.graph_idle_s)


def _accuracy_section(results, sizes: Sizes, arm: str, vision: str, log: Log,
                      progress: bool) -> None:
    projected = results['accuracy'].get(f'{arm}/projected')
    best = best_variant_of(projected) if projected and vision != 'projected' else None
    entry, curve = run_accuracy(arm, vision, getattr(sizes, vision), sizes.seed, best, log,
                                progress)
    results['accuracy'][f'{arm}/{vision}'] = entry
    results['learning_curves'][f'{arm}/{vision}'] = curve


def _finish(results, start: float, cpu_start: float) -> None:
    results['wall_s']['total'] = time.monotonic() - start
    results['cpu_s']['total'] = cpu_seconds() - cpu_start
    results['complete'] = results['sections_done'] == results['sections_planned']
    try:
        results['machine']['load_average_at_end'] = list(os.getloadavg())
    except OSError:
        pass


def _check(sizes: Sizes, args: argparse.Namespace) -> None:
    if (args.cerebellar_targets is not None and args.cerebellar_targets < 1) or \
            (args.max_iterations is not None and args.max_iterations < 1):
        raise ConfigError('--cerebellar-targets and --max-iterations must be >= 1')
    for vs in (sizes.projected, sizes.rendered):
        for arm in args.arms:
            if len([n for n in vs.curve_steps if n <= vs.record_steps[arm]]) < 2:
                raise ConfigError(f'sizes: fewer than 2 learning-curve points for {arm}')


def write_all(results: dict[str, Any], out_dir: Path, latest: Path | None, log: Log,
              plots: bool = True) -> None:
    """results.json, report.md, the plots if `plots`; and `latest` (the main table) with
    them."""
    from softarm_control.bench import report as br
    files = br.write_outputs(out_dir, results, plots)
    if latest is not None and plots:
        rel = os.path.relpath(out_dir, latest.parent)
        br.write_atomic(latest, br.main_table(results) +
                        f'\n![reach error against babbling steps]({rel}/learning_curves.png)\n'
                        f'\n![training throughput, ours vs MiniSom]({rel}/throughput.png)\n'
                        f'\nFull report: [{rel}/report.md]({rel}/report.md)\n')
        files.append(latest)
        # The README's results section follows the default report (bench/results/<date>/).
        from softarm_control.bench import readme
        root = latest.parents[2]
        if readme.update(root / 'README.md', results,
                         os.path.relpath(out_dir / 'results.json', root)):
            files.append(root / 'README.md')
    log('wrote ' + ', '.join(str(f) for f in files))


def merge_results(base: dict[str, Any], other: dict[str, Any]) -> None:
    """Put into `base` every section `other` completed (a later run of a section wins)."""
    if other.get('mode') != base.get('mode') or other.get('seed') != base.get('seed'):
        raise ConfigError(f"cannot merge a {other.get('mode')} run (seed {other.get('seed')}) "
                          f"into a {base.get('mode')} run (seed {base.get('seed')})")
    added = []
    for label in other.get('sections_done', []):
        if label == 'compute':
            base['compute'].update({k: v for k, v in other['compute'].items()
                                    if k not in ('latency', 'graph')})
            base['scaling'] = other['scaling']
        elif label in ('latency', 'graph'):
            base['compute'][label] = other['compute'][label]
        else:
            key = label.split(' ', 1)[1]
            base['accuracy'][key] = other['accuracy'][key]
            base['learning_curves'][key] = other['learning_curves'][key]
        base['wall_s'][label] = other['wall_s'][label]
        base['cpu_s'][label] = other['cpu_s'][label]
        if label not in base['sections_done']:
            base['sections_done'].append(label)
        if label not in base['sections_planned']:
            base['sections_planned'].append(label)
        added.append(label)
    base.setdefault('merged_runs', []).append(
        {'command': other.get('command'), 'sections': added,
         'wall_total_s': other['wall_s'].get('total'), 'cpu_total_s': other['cpu_s'].get('total'),
         'load_average_at_start': other['machine'].get('load_average_at_start')})
    base['complete'] = all(x in base['sections_done'] for x in base['sections_planned'])


def combine_seeds(runs: list[dict[str, Any]], paths: list[str]) -> dict[str, Any]:
    """The first seed's results with the figures over every seed (`seeds`) beside them;
    `paths`: where each seed's results.json is, for the report to cite."""
    import copy

    from softarm_control.bench.seeds import aggregate
    combined = copy.deepcopy(runs[0])
    combined['seeds'] = aggregate(runs)
    combined['seeds']['runs'] = [{'seed': r.get('seed'), 'results': p, 'command': r.get('command'),
                                  'git': r.get('machine', {}).get('git')}
                                 for r, p in zip(runs, paths)]
    combined['complete'] = all(r.get('complete') for r in runs)
    return combined


def rewrite_from_json(args: argparse.Namespace, root: Path, log: Log) -> int:
    import json

    from softarm_control.bench.seeds import SeedsError
    try:
        by_seed: dict[Any, tuple[dict[str, Any], Path]] = {}
        for path in args.from_json:
            run_ = json.loads(path.read_text())
            if run_.get('seed') in by_seed:     # another part of the same seed's run
                merge_results(by_seed[run_.get('seed')][0], run_)
            else:
                by_seed[run_.get('seed')] = (run_, path)
        runs = list(by_seed.values())
        out_dir = args.out if args.out is not None else args.from_json[0].resolve().parent
        if len(runs) == 1:
            results = runs[0][0]
        else:   # several seeds: the figures over them, each seed's file cited from out_dir
            results = combine_seeds([r for r, _ in runs],
                                    [os.path.relpath(p.resolve(), out_dir.resolve())
                                     for _, p in runs])
    except (OSError, ValueError, KeyError, ConfigError, SeedsError) as exc:
        print(f'softarm bench: error: --from-json: {exc}', file=sys.stderr)
        return 2
    results['notes'] = list(results.get('notes', [])) + list(args.note)
    latest = root / 'latest.md' if out_dir.resolve().parent == root.resolve() else None
    write_all(results, out_dir, latest, log)
    return 0


def run(args: argparse.Namespace) -> int:
    root = Path(__file__).resolve().parents[2] / 'bench' / 'results'
    if args.from_json is not None:
        return rewrite_from_json(args, root, Log(not args.quiet))
    today = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d')
    out_dir = args.out if args.out is not None else root / today
    latest = root / 'latest.md' if args.out is None else None
    log = Log(not args.quiet)
    if not args.seeds or len(args.seeds) == 1:     # one seed: a plain run
        seed = args.seeds[0] if args.seeds else args.seed
        return measure(args, seed, list(args.skip), out_dir, latest, log)[0]
    if len(set(args.seeds)) != len(args.seeds):
        print(f'softarm bench: error: --seeds {args.seeds}: each seed once', file=sys.stderr)
        return 2
    runs, paths, status = [], [], 0
    for i, seed in enumerate(args.seeds):
        # the compute, latency and graph sections do not depend on the seed: measured once
        skip = list(args.skip) + ([] if i == 0 else ['compute', 'latency', 'graph'])
        log(f'seed {seed} ({i + 1} of {len(args.seeds)})')
        code, results = measure(args, seed, skip, out_dir / f'seed-{seed}', None, log)
        if results is None:
            return code
        status = status or code
        runs.append(results)
        paths.append(f'seed-{seed}/results.json')
        if len(runs) >= 2:      # after every seed: an interrupted run keeps what it measured
            write_all(combine_seeds(runs, paths), out_dir, latest, log)
    return status


def measure(args: argparse.Namespace, seed: int, skip: list[str], out_dir: Path,
            latest: Path | None, log: Log) -> tuple[int, dict[str, Any] | None]:
    """One run on one seed: (exit status, its results; None if it could not start)."""
    sizes = quick_sizes(seed) if args.quick else default_sizes(seed)
    for vs in (sizes.projected, sizes.rendered):   # overrides land in results['sizes']
        for arm in ARMS:
            if args.cerebellar_targets is not None:
                vs.cerebellar_targets[arm] = args.cerebellar_targets
            if args.max_iterations is not None:
                vs.max_iterations[arm] = args.max_iterations
    try:
        _check(sizes, args)
    except ConfigError as exc:
        print(f'softarm bench: error: {exc}', file=sys.stderr)
        return 2, None
    from softarm_control.bench import report as br
    today = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d')
    progress = not args.quiet
    results: dict[str, Any] = {
        'date': today, 'mode': sizes.mode, 'seed': sizes.seed,
        # what the accuracy rows ran: the classes the nodes run, in one process
        'path': 'in-process through the classes the nodes run (the practice: PracticeLoop '
                'in SimulatedGraph, as the cerebellar_corrector node runs it)',
        'command': 'softarm bench ' + ' '.join(shlex.quote(a) for a in sys.argv[2:])
        if sys.argv[1:2] == ['bench'] else 'softarm bench' + (' --quick' if args.quick else ''),
        'machine': br.machine_info(), 'sizes': dataclasses.asdict(sizes),
        'accuracy': {}, 'learning_curves': {}, 'compute': {}, 'scaling': [], 'wall_s': {},
        'cpu_s': {}}
    log(f'{sizes.mode} sizes; machine: {br.machine_line(results["machine"])}')
    start, cpu_start = time.monotonic(), cpu_seconds()
    plan = []            # (section label, function); compute first: it is the cheapest
    if 'compute' not in skip:
        plan.append(('compute', lambda: _compute_section(results, sizes, args, log, progress)))
    if 'latency' not in skip:
        plan.append(('latency', lambda: _latency_section(results, sizes, log)))
    if 'graph' not in skip:
        plan.append(('graph', lambda: _graph_section(results, sizes, log)))
    if 'accuracy' not in skip:
        # every arm's projected run first (the paper's comparisons), then the rendered ones,
        # which reuse the best cerebellar variant found with projected vision
        for vision in (v for v in VISIONS if v in args.vision):
            for arm in args.arms:
                plan.append((f'accuracy {arm}/{vision}', lambda arm=arm, vision=vision:
                             _accuracy_section(results, sizes, arm, vision, log, progress)))
    results['sections_planned'] = [label for label, _ in plan]
    results['sections_done'] = []
    try:
        for label, section in plan:
            t0, c0 = time.monotonic(), cpu_seconds()
            section()
            results['wall_s'][label] = time.monotonic() - t0
            # the latency graph's nodes are not children of this process: not counted
            results['cpu_s'][label] = cpu_seconds() - c0
            results['sections_done'].append(label)
            _finish(results, start, cpu_start)
            # a partial report after every section: an interrupted run keeps what it measured
            # (`--from-json` draws its plots); the plots once, after the last (matplotlib
            # took 1.5-2 s of a core for each of 12 sections of the quick run)
            write_all(results, out_dir, latest, log, plots=label == plan[-1][0])
    except ConfigError as exc:
        print(f'softarm bench: error: {exc}', file=sys.stderr)
        return 2, results
    print(br.report_markdown(results, []).split('## Plots')[0])
    # A section that ran but could not measure (the graph did not start) fails the command:
    # its report says "not measured", and a benchmark run that lost a section is not a pass.
    lost = [f"{key} ({results['compute'][key].get('reason')})" for key in ('latency', 'graph')
            if key in results['compute'] and not results['compute'][key].get('available')]
    if lost:
        print('softarm bench: error: not measured: ' + '; '.join(lost), file=sys.stderr)
        return 1, results
    return 0, results
