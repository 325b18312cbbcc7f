"""Files are replaced whole or not at all."""

import os

import numpy as np
import pytest

from softarm_core import atomic_write


def test_replaces_whole_file_and_leaves_no_temp(tmp_path):
    path = tmp_path / 'sub' / 'r.json'
    atomic_write.write_text(path, 'one')
    atomic_write.write_text(path, 'two')
    assert path.read_text() == 'two'
    assert sorted(p.name for p in path.parent.iterdir()) == ['r.json']
    assert oct(path.stat().st_mode & 0o777) != oct(0o600), 'mkstemp permissions leaked'


def test_failure_keeps_the_old_file(tmp_path):
    path = tmp_path / 'map.npz'
    atomic_write.savez(path, {'a': np.arange(3)})
    with pytest.raises(RuntimeError):
        with atomic_write.atomic_open(path, 'wb') as fh:
            fh.write(b'half')
            raise RuntimeError('crash while writing')
    with np.load(path) as npz:
        np.testing.assert_array_equal(npz['a'], np.arange(3))
    assert os.listdir(tmp_path) == ['map.npz']


def test_atomic_path_for_name_based_writers(tmp_path):
    path = tmp_path / 'plot.png'
    with atomic_write.atomic_path(path, suffix='.png') as tmp:
        assert tmp.suffix == '.png' and tmp.parent == tmp_path
        tmp.write_bytes(b'\x89PNG')
    assert path.read_bytes() == b'\x89PNG'


def test_bad_mode():
    with pytest.raises(ValueError, match='mode'):
        with atomic_write.atomic_open('x', 'a'):
            pass
