"""Calibration of the servo drives: encoder counts <-> rad, kPa gauge <-> valve drive units.

Pure (a YAML loader and numpy). File format (`config/drive_calibration.yaml`):

    version: 1
    joints:                     # in encoder / drive order
      - name: shoulder_yaw      # the joint name published on joint_states
        counts_per_rev: 20000   # optical encoder counts per joint revolution (> 0)
        zero_count: 0           # count at 0 rad
        direction: 1            # +1 or -1: sign of rad per count
        units_per_kpa: 100.0    # valve drive units per kPa gauge (> 0), same for both chambers
        offset_units: 0         # drive units at 0 kPa

angle = direction * (count - zero_count) * 2 pi / counts_per_rev
units = round(offset_units + units_per_kpa * kPa), which must fit the u16 of the protocol.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from softarm_core.drive_protocol import MAX_JOINTS

VERSION = 1
_FIELDS = ('name', 'counts_per_rev', 'zero_count', 'direction', 'units_per_kpa', 'offset_units')
U16_MAX = 0xFFFF


class CalibrationError(ValueError):
    """The calibration file is missing, malformed, or a value is out of range (named)."""


@dataclass(frozen=True)
class DriveCalibration:
    """Arrays of shape (J,), one entry per joint in drive order."""

    joint_names: tuple[str, ...]
    counts_per_rev: np.ndarray
    zero_count: np.ndarray
    direction: np.ndarray
    units_per_kpa: np.ndarray
    offset_units: np.ndarray

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def max_kpa(self) -> float:
        """The highest pressure every chamber's drive units can express."""
        return float(np.min((U16_MAX - self.offset_units) / self.units_per_kpa))

    @property
    def min_kpa(self) -> float:
        """The lowest pressure every chamber can express (drive unit 0)."""
        return float(np.max(-self.offset_units / self.units_per_kpa)) + 0.0  # no -0.0

    def counts_to_rad(self, counts: np.ndarray) -> np.ndarray:
        """counts: (J,) int -> (J,) rad."""
        c = np.asarray(counts, dtype=np.float64)
        return self.direction * (c - self.zero_count) * (2.0 * math.pi) / self.counts_per_rev

    def rad_to_counts(self, rad: np.ndarray) -> np.ndarray:
        """(J,) rad -> (J,) int64 counts (the drive side; rounds to the encoder's resolution)."""
        r = np.asarray(rad, dtype=np.float64)
        return np.rint(self.zero_count + self.direction * r * self.counts_per_rev
                       / (2.0 * math.pi)).astype(np.int64)

    def kpa_to_units(self, kpa: np.ndarray) -> np.ndarray:
        """(J, 2) kPa -> (J, 2) int64 drive units; ValueError if any falls outside the u16."""
        p = np.asarray(kpa, dtype=np.float64)
        if p.shape != (self.n_joints, 2):
            raise ValueError(f'pressures: expected shape ({self.n_joints}, 2), got {p.shape}')
        if not np.isfinite(p).all():
            raise ValueError('pressures: NaN or inf')
        units = np.rint(self.offset_units[:, None] + self.units_per_kpa[:, None] * p)
        if (units < 0).any() or (units > U16_MAX).any():
            raise ValueError(f'pressures: beyond the drive range [{self.min_kpa:.1f}, '
                             f'{self.max_kpa:.1f}] kPa')
        return units.astype(np.int64)

    def units_to_kpa(self, units: np.ndarray) -> np.ndarray:
        """(J, 2) drive units -> (J, 2) kPa."""
        u = np.asarray(units, dtype=np.float64)
        return (u - self.offset_units[:, None]) / self.units_per_kpa[:, None]

    def vent_units(self, kpa: float) -> int:
        """The single VENT level (drive units) for `kpa` on every chamber (joint 0's scale)."""
        return int(self.kpa_to_units(np.full((self.n_joints, 2), kpa))[0, 0])


def _number(where: str, key: str, value: object, *, integer: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or (integer and not isinstance(value, int)) or not math.isfinite(value):
        kind = 'an integer' if integer else 'a finite number'
        raise CalibrationError(f'{where}.{key}: expected {kind}, got {value!r}')
    return value


def parse_calibration(tree: object, source: str = '<calibration>') -> DriveCalibration:
    """Validate a parsed YAML tree; every error names `source` and the offending key."""
    if not isinstance(tree, dict):
        raise CalibrationError(f'{source}: expected a mapping with keys version, joints')
    unknown = sorted(set(tree) - {'version', 'joints'})
    if unknown:
        raise CalibrationError(f'{source}: unknown key(s) {unknown}')
    if tree.get('version') != VERSION:
        raise CalibrationError(f'{source}: version {tree.get("version")!r}, expected {VERSION}')
    joints = tree.get('joints')
    if not isinstance(joints, list) or not 1 <= len(joints) <= MAX_JOINTS:
        raise CalibrationError(f'{source}: joints must be a list of 1..{MAX_JOINTS} entries')
    cols: dict[str, list] = {k: [] for k in _FIELDS}
    for i, joint in enumerate(joints):
        where = f'{source}: joints[{i}]'
        if not isinstance(joint, dict):
            raise CalibrationError(f'{where}: expected a mapping')
        missing = [k for k in _FIELDS if k not in joint]
        extra = sorted(set(joint) - set(_FIELDS))
        if missing or extra:
            raise CalibrationError(f'{where}: missing {missing}, unknown {extra}')
        name = joint['name']
        if not isinstance(name, str) or not name:
            raise CalibrationError(f'{where}.name: expected a non-empty string')
        if _number(where, 'counts_per_rev', joint['counts_per_rev'], integer=True) <= 0:
            raise CalibrationError(f'{where}.counts_per_rev: must be > 0')
        _number(where, 'zero_count', joint['zero_count'], integer=True)
        if joint['direction'] not in (1, -1) or isinstance(joint['direction'], bool):
            raise CalibrationError(f'{where}.direction: must be 1 or -1, '
                                   f'got {joint["direction"]!r}')
        if _number(where, 'units_per_kpa', joint['units_per_kpa']) <= 0:
            raise CalibrationError(f'{where}.units_per_kpa: must be > 0')
        offset = _number(where, 'offset_units', joint['offset_units'], integer=True)
        if not 0 <= offset <= U16_MAX:
            raise CalibrationError(f'{where}.offset_units: must be in 0..{U16_MAX}')
        for k in _FIELDS:
            cols[k].append(joint[k])
    if len(set(cols['name'])) != len(cols['name']):
        raise CalibrationError(f'{source}: duplicate joint names {cols["name"]}')
    return DriveCalibration(
        joint_names=tuple(cols['name']),
        counts_per_rev=np.array(cols['counts_per_rev'], dtype=np.float64),
        zero_count=np.array(cols['zero_count'], dtype=np.float64),
        direction=np.array(cols['direction'], dtype=np.float64),
        units_per_kpa=np.array(cols['units_per_kpa'], dtype=np.float64),
        offset_units=np.array(cols['offset_units'], dtype=np.float64))


def load_calibration(path: str | Path) -> DriveCalibration:
    path = Path(path)
    try:
        tree = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise CalibrationError(f'{path}: no such calibration file') from None
    except yaml.YAMLError as exc:
        raise CalibrationError(f'{path}: not valid YAML ({exc})') from None
    return parse_calibration(tree, str(path))


def resolve_calibration_path(name: str) -> Path:
    """An absolute path as is; a relative one against the package's config directory."""
    path = Path(name).expanduser()
    if path.is_absolute():
        return path
    from softarm_core.paths import config_dir
    return config_dir() / path
