"""ROS 2 parameter files as typed dataclass configs, validated with errors that name the key.

The same `config/<arm>.yaml` feeds the nodes (through `--ros-args --params-file`) and the
in-process experiments (through `load_node_params`), so both see the same values and the
same validation. Layout of a file (the ROS 2 format):

    /**:                      # keys every node reads (arm, use_sim_time, ...)
      ros__parameters: {...}
    sofm_controller:          # keys of one node
      ros__parameters: {...}

Nested mappings become dotted keys (`camera: {width: 640}` -> `camera.width`), as in ROS 2.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from softarm_core.arms import ARMS

T = TypeVar('T')
SHARED = '/**'
PARAMS = 'ros__parameters'
#: parameters every rclpy node has; they belong to ROS, never to a node's config dataclass.
ROS_RESERVED = frozenset({'use_sim_time', 'start_type_description_service'})


class ConfigError(ValueError):
    """A configuration value or file is wrong; the text names the file, node and key."""


def check_arm(arm: str) -> None:
    """ConfigError unless `arm` is one of the known arms (`softarm_core.arms.ARMS`)."""
    if arm not in ARMS:
        raise ConfigError(f'arm: {arm!r} is not one of {list(ARMS)}')


def require_positive(cfg: object, keys: typing.Iterable[str], prefix: str = '') -> None:
    """ConfigError naming `prefix + key` unless every field `key` of `cfg` is > 0 (NaN is not)."""
    for key in keys:
        value = getattr(cfg, key)
        if not value > 0:
            raise ConfigError(f'{prefix}{key}: {value} must be > 0')


def _flatten(prefix: str, tree: dict[str, Any], out: dict[str, Any]) -> None:
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            _flatten(f'{name}.', value, out)
        else:
            out[name] = value


def read_param_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """{node name or '/**': {dotted key: value}} from a ROS 2 parameter file."""
    path = Path(path)
    try:
        tree = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f'{path}: no such parameter file') from None
    except yaml.YAMLError as exc:
        raise ConfigError(f'{path}: not valid YAML ({exc})') from None
    if not isinstance(tree, dict):
        raise ConfigError(f'{path}: expected a mapping of node names to ros__parameters')
    out: dict[str, dict[str, Any]] = {}
    for node, section in tree.items():
        if not isinstance(section, dict) or set(section) != {PARAMS}:
            raise ConfigError(f'{path}: node {node!r} must hold exactly one key {PARAMS!r}')
        flat: dict[str, Any] = {}
        _flatten('', section[PARAMS] or {}, flat)
        out[str(node).lstrip('/') if node != SHARED else SHARED] = flat
    return out


def load_node_params(path: str | Path, node: str) -> dict[str, Any]:
    """The parameters `node` gets from `path`: shared keys, overridden by its own section."""
    sections = read_param_file(path)
    return {**sections.get(SHARED, {}), **sections.get(node, {})}


def _coerce(cls_name: str, key: str, hint: Any, value: Any) -> Any:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _coerce(cls_name, key, inner[0], value)
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f'{key}: {value!r} is not one of {list(args)}')
        return value
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f'{key}: expected a list, got {value!r}')
        elem = args[0] if args else Any
        return origin(_coerce(cls_name, f'{key}[{i}]', elem, v) for i, v in enumerate(value))
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f'{key}: expected true or false, got {value!r}')
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f'{key}: expected an integer, got {value!r}')
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f'{key}: expected a number, got {value!r}')
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f'{key}: expected a string, got {value!r}')
        return value
    return value


def from_params(cls: type[T], params: dict[str, Any], *, prefix: str = '',
                strict: bool = True, where: str = '', base: T | None = None) -> T:
    """Build dataclass `cls` from `params[prefix + field]`, defaults for absent keys.

    base: the defaults to start from (e.g. a nested field's `default_factory` instance);
    None means the class defaults.

    strict: keys under `prefix` that `cls` does not know raise (a typo must not be ignored).
    Values are type-checked from the annotations; a dataclass may define `validate()` for
    range checks, raising ConfigError itself.
    """
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    ctx = f'{where}: ' if where else ''
    if strict:
        known = {prefix + name for name in fields}
        unknown = sorted(k for k in params if k.startswith(prefix) and k not in known
                         and k not in ROS_RESERVED
                         and not any(k.startswith(prefix + n + '.') for n in fields))
        if unknown:
            raise ConfigError(f'{ctx}unknown parameter(s) {unknown}; known: {sorted(known)}')
    kwargs: dict[str, Any] = {}
    for name, field in fields.items():
        key = prefix + name
        hint = hints[name]
        if dataclasses.is_dataclass(hint):
            nested_base = getattr(base, name) if base is not None else _field_default(field)
            kwargs[name] = from_params(hint, params, prefix=f'{key}.', strict=strict,
                                       where=where, base=nested_base)
        elif key in params:
            try:
                kwargs[name] = _coerce(cls.__name__, key, hint, params[key])
            except ConfigError as exc:
                raise ConfigError(f'{ctx}{exc}') from None
    try:
        obj = dataclasses.replace(base, **kwargs) if base is not None else cls(**kwargs)
        validate = getattr(obj, 'validate', None)
        if validate is not None:
            validate()
    except ConfigError as exc:
        raise ConfigError(f'{ctx}{exc}') from None
    return obj


def _field_default(field: dataclasses.Field) -> Any:
    """The field's default value, or None when it has none."""
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return field.default_factory()  # type: ignore[misc]
    return None


def field_keys(cls: type, prefix: str = '') -> dict[str, Any]:
    """{dotted key: default} for every (nested) field of dataclass `cls`."""
    out: dict[str, Any] = {}
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(hints[f.name]):
            out.update(field_keys(hints[f.name], f'{prefix}{f.name}.'))
        else:
            out[prefix + f.name] = _field_default(f)
    return out


def load_arm_node_config(cls: type[T], arm: str, node: str, path: str | Path | None = None) -> T:
    """The `node` section (with the shared keys) of config/<arm>.yaml, or of `path`, as `cls`.

    The in-process twin of `base_node.declare_config`: same file, same validation. `arm`
    names the file (an arm, or `hardware`); `cls` must have an `arm` field, and a file named
    after an arm but written for another one is refused.
    """
    from softarm_core.paths import arm_config
    path = Path(path) if path is not None else arm_config(arm)
    cfg = from_params(cls, load_node_params(path, node), where=f'{path}: {node}')
    if arm in ARMS and getattr(cfg, 'arm') != arm:
        raise ConfigError(f'{path}: arm is {getattr(cfg, "arm")!r}, expected {arm!r}')
    return cfg
