"""The experiment's PNG plots: lattice geometry and that each plot writes a real PNG."""

import numpy as np

from softarm_control.experiment.plots import (
    lattice_lines,
    plot_errors,
    plot_lattice,
    plot_learning_curve,
)
from softarm_control.experiment.procedure import ExperimentResults, TargetResult

PNG = b'\x89PNG\r\n\x1a\n'


def test_lattice_lines_join_neighbours_along_each_axis():
    shape = (3, 4)
    pts = np.stack(np.meshgrid(np.arange(3), np.arange(4), indexing='ij'), -1).reshape(-1, 2)
    lines = lattice_lines(pts.astype(float), shape)
    assert len(lines) == 4 + 3                     # 4 lines of 3 along axis 0, 3 of 4 along 1
    for line in lines:                             # consecutive points are lattice neighbours
        steps = np.abs(np.diff(line, axis=0)).sum(axis=1)
        assert np.all(steps == 1)


def test_plots_write_png(tmp_path):
    rng = np.random.default_rng(0)
    path = plot_lattice(tmp_path / 'lattice.png', rng.uniform(0, 320, (20, 2)), (4, 5),
                        rng.uniform(0, 320, (50, 2)), rng.uniform(0, 320, (5, 2)), (320, 240))
    assert path.read_bytes()[:8] == PNG
    targets = [TargetResult(i, [0.0, 0.0, 0.0], untrained_m=0.3, basic_m=0.03 + 0.01 * i,
                            cerebellar_m=0.003, practice_iterations=3,
                            curve_m=[(1, 0.02), (2, 0.01), (3, 0.003)]) for i in range(4)]
    res = ExperimentResults('planar', 100, 1, 'graph', 1.0, targets)
    assert plot_errors(tmp_path / 'errors.png', res).read_bytes()[:8] == PNG
    assert plot_learning_curve(tmp_path / 'curve.png', res).read_bytes()[:8] == PNG
    for t in targets:
        t.curve_m = []
    assert plot_learning_curve(tmp_path / 'none.png', res) is None
    assert not list(tmp_path.glob('.*'))


def test_write_plots_with_a_saved_map(tmp_path):
    from softarm_control.experiment.plots import write_plots
    from softarm_control.learning.sofm import MapConfig, MapDims, SensoryMotorMap
    from softarm_core.arm_api import CameraModel

    smap = SensoryMotorMap(MapConfig(lattice=[4, 5]), MapDims('planar', 2, 3, 3))
    map_file = smap.save(tmp_path / 'map.npz')
    cam = CameraModel('overhead', 320, 240, np.array([[300.0, 0, 160], [0, 300, 120], [0, 0, 1]]),
                      np.array([0.0, 0.0, 2.0]), np.diag([1.0, -1.0, -1.0]))
    targets = [TargetResult(i, [0.1 * i, 0.0, 0.0], basic_m=0.01) for i in range(3)]
    res = ExperimentResults('planar', 100, 1, 'graph', 1.0, targets)
    warnings = []
    paths = write_plots(res, tmp_path, {'overhead': cam}, map_file=map_file,
                        babble_hand_px={'overhead': np.full((10, 2), 100.0)}, warn=warnings.append)
    assert sorted(p.name for p in paths) == ['errors.png', 'lattice.png']
    assert warnings == ['no learning curve: the cerebellar stage did not run']
    paths = write_plots(res, tmp_path, {'overhead': cam}, map_file=tmp_path / 'nope.npz',
                        warn=warnings.append)
    assert [p.name for p in paths] == ['errors.png'] and 'no map file' in warnings[-1]
    paths = write_plots(res, tmp_path / 'practice', {'overhead': cam}, map_file=map_file,
                        lattice=False, warn=warnings.append)
    assert [p.name for p in paths] == ['errors.png']
