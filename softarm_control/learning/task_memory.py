"""The task memory persists with the map: extra arrays in the map's versioned `.npz`.

The map file (`softarm_control.learning.sofm`, format `softarm_control.learning.sofm`) is written by
`SensoryMotorMap.save`; its loader ignores arrays it does not know. This module adds the
cerebellar stage's arrays to the same file under the prefix `cerebellum.` (no pickle):

    cerebellum.meta         JSON: format `softarm_control.learning.cerebellum`, version, arm, variant,
                            n_motors, n_views, workspace extent (scaled units), config
    cerebellum.phi          (D,)   the neurons' phi_j
    cerebellum.targets      (K, d) task keys (scaled observation units)
    cerebellum.neurons      (K,)   c of each task
    cerebellum.e            (K, m) stored projections
    cerebellum.corrections  (K, m) stored cerebellar output (V_s + this reaches the task)
    cerebellum.tolerance    ()     task tolerance (scaled units)

`save_with_map(smap, cb, path)` writes the map (its own save, so its format and checks) and
then the whole file again with these arrays added, through a temp file and a rename, so a
crash never leaves a truncated file. Hook for the map's own writers: a later
`SensoryMotorMap.save` to the same path writes the map alone (the memory is dropped), so the
corrector saves after the map (the node re-attaches the memory on every stored task).
"""

from __future__ import annotations

import dataclasses
import json
import zipfile
from pathlib import Path

import numpy as np

from softarm_control.learning.cerebellum import Cerebellum, CerebellumConfig, TaskMemory
from softarm_control.learning.sofm import SensoryMotorMap
from softarm_core import atomic_write

PREFIX = 'cerebellum.'
MEMORY_FORMAT = 'softarm_control.learning.cerebellum'
MEMORY_VERSION = 1


class MemoryFileError(ValueError):
    """The task memory in a map file cannot be used; the text names the file and why."""


def memory_arrays(cb: Cerebellum, arm: str) -> dict[str, np.ndarray]:
    meta = {'format': MEMORY_FORMAT, 'version': MEMORY_VERSION, 'arm': arm,
            'n_motors': cb.n_motors, 'n_views': cb.n_views, 'extent': cb.extent,
            'scale': None if cb.scale is None else cb.scale.tolist(),
            'config': dataclasses.asdict(cb.cfg)}
    out = {f'{PREFIX}meta': np.array(json.dumps(meta)), f'{PREFIX}phi': cb.cset.phi}
    out.update({f'{PREFIX}{k}': v for k, v in cb.memory.to_arrays().items()})
    return out


def save_with_map(smap: SensoryMotorMap, cb: Cerebellum, path: str | Path) -> Path:
    """Write the map and the task memory of `cb` into one `.npz` at `path`."""
    path = smap.save(path)
    attach_to_map_file(path, cb, smap.dims.arm)
    return path


def attach_to_map_file(path: str | Path, cb: Cerebellum, arm: str) -> None:
    """Add (or replace) the task memory in an existing map file (for the node, which has no
    map object); the map's arrays are kept as they are."""
    path = Path(path)
    data = _read(path)
    data = {k: v for k, v in data.items() if not k.startswith(PREFIX)}
    data.update(memory_arrays(cb, arm))
    atomic_write.savez(path, data)


def _read(path: Path) -> dict[str, np.ndarray]:
    if not path.is_file():
        raise MemoryFileError(f'{path}: no such map file')
    try:
        with np.load(path, allow_pickle=False) as npz:
            return {key: npz[key] for key in npz.files}
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
        raise MemoryFileError(f'{path}: truncated or not an .npz file ({exc})') from None


def load_memory(path: str | Path, arm: str, cfg: CerebellumConfig | None = None,
                n_motors: int | None = None) -> Cerebellum | None:
    """The Cerebellum stored in the map file at `path` (phi, memory, extent), or None if the
    file holds a map without a task memory. `cfg` (if given) replaces the stored config
    except the neuron count, which must match the stored phi."""
    path = Path(path)
    data = _read(path)
    if f'{PREFIX}meta' not in data:
        return None
    try:
        meta = json.loads(str(data[f'{PREFIX}meta']))
    except json.JSONDecodeError as exc:
        raise MemoryFileError(f'{path}: corrupt task memory metadata ({exc})') from None
    if not isinstance(meta, dict) or meta.get('format') != MEMORY_FORMAT:
        raise MemoryFileError(f'{path}: the {PREFIX}* arrays are not a {MEMORY_FORMAT} memory')
    if meta.get('version') != MEMORY_VERSION:
        raise MemoryFileError(f'{path}: task memory version {meta.get("version")!r}, this code '
                              f'reads version {MEMORY_VERSION}')
    if meta.get('arm') != arm:
        raise MemoryFileError(f'{path}: the task memory is for arm {meta.get("arm")!r}, '
                              f'not {arm!r}')
    if n_motors is not None and meta.get('n_motors') != n_motors:
        raise MemoryFileError(f'{path}: the task memory has {meta.get("n_motors")} motors, '
                              f'expected {n_motors}')
    try:
        stored_cfg = CerebellumConfig(**meta['config'])
        phi = data[f'{PREFIX}phi']
        use = cfg if cfg is not None else stored_cfg
        use = dataclasses.replace(use, neurons=int(phi.size))
        scale = None if meta.get('scale') is None else np.asarray(meta['scale'])
        cb = Cerebellum(use, int(meta['n_motors']), float(meta['extent']),
                        n_views=int(meta['n_views']), scale=scale)
        cb.cset.phi = np.asarray(phi, dtype=np.float64)
        arrays = {k[len(PREFIX):]: v for k, v in data.items() if k.startswith(PREFIX)}
        cb.memory = TaskMemory.from_arrays(arrays, cb.n_motors)
    except (KeyError, TypeError, ValueError) as exc:
        raise MemoryFileError(f'{path}: bad task memory ({exc})') from None
    if not (np.isfinite(cb.memory.targets).all() and np.isfinite(cb.memory.corrections).all()):
        raise MemoryFileError(f'{path}: the task memory contains NaN or inf')
    return cb
