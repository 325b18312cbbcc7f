"""Checks several nodes' parameters share."""

from __future__ import annotations

from softarm_core.config import ConfigError
from softarm_msgs import names


def check_cameras(cameras: list[str]) -> None:
    """ConfigError unless `cameras` is a non-empty list of distinct, valid camera names."""
    if not cameras:
        raise ConfigError('cameras: at least one camera is needed')
    if len(set(cameras)) != len(cameras):
        raise ConfigError(f'cameras: {cameras} has duplicates')
    for cam in cameras:
        try:
            names.image_raw(cam)
        except ValueError as exc:
            raise ConfigError(f'cameras: {exc}') from None
