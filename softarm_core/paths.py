"""Where the package's data lives: the source tree (editable install) or the ROS share dir."""

from __future__ import annotations

from pathlib import Path

PACKAGE = 'softarm_control'
_SOURCE_ROOT = Path(__file__).resolve().parent.parent


def config_dir() -> Path:
    """`config/` of the source tree, else `share/softarm_control/config` of an install."""
    if (_SOURCE_ROOT / 'config').is_dir():
        return _SOURCE_ROOT / 'config'
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(PACKAGE)) / 'config'
    except (ImportError, LookupError) as exc:  # LookupError: PackageNotFoundError
        raise FileNotFoundError(f'cannot find the config directory of {PACKAGE}: {exc}') from None


def arm_config(arm: str) -> Path:
    """The parameter file of an arm (`planar`, `limb3d`, `softarm`, `hardware`)."""
    path = config_dir() / f'{arm}.yaml'
    if not path.is_file():
        known = sorted(p.stem for p in config_dir().glob('*.yaml'))
        raise FileNotFoundError(f'no parameter file for arm {arm!r} (known: {known})')
    return path

