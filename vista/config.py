"""Parameters: the config dataclasses are the schema, YAML holds presets and overrides.

Every configurable part has one dataclass (`vista.online.MapConfig`, `vista.splat.TrainConfig`,
`vista.plan.VistaPlannerConfig`, ...) whose field defaults are the only place a default is
written. The Hydra configs (configs/) start every group from its dataclass's defaults (Hydra's
ConfigStore, `vista.study.configs.register_schemas`) and change only what a preset or a study
changes. `to_config` is the one way from a config node or mapping to a typed config:

    cfg = to_config(MapConfig, hydra_cfg.map, "map")     # DictConfig, dict or None (the defaults)
    cfg = to_config(StreamingConfig, {"train": {"sh_degree": 0}})   # the rest: the defaults

Bad input raises `ConfigError` (a ValueError) naming the key's full path and what was expected:
an unknown key, a value of the wrong type (an int field takes ints only, never a bool; a float
field takes ints too, as floats), the wrong length of a tuple; the dataclass's own checks (ranges)
report through the same path. A mapping for a nested config overrides that field's default
(`StreamingConfig.train`'s default is the online schedule, not `TrainConfig()`).
"""

from __future__ import annotations

import dataclasses
import functools
import types
import typing
from collections.abc import Mapping

__all__ = ["ConfigError", "defaults_of", "to_config"]


class ConfigError(ValueError):
    """A config value that cannot be converted (the message names the key)."""


def to_config(cls, values=None, where: str | None = None):
    """The dataclass `cls` from `values` (an OmegaConf node, a mapping, an instance of `cls`, or
    None for the defaults); lists become tuples where the field is a tuple. `where` is the path of
    `values` in errors ("map": "map.voxel_size: ..."; default the class's name; "": the root)."""
    return _build(cls, _plain(values), cls.__name__ if where is None else where, None)


def defaults_of(cls, exclude: tuple[str, ...] = ()) -> dict:
    """The defaults of dataclass `cls` as plain data (tuples as lists, nested configs as dicts),
    without the top-level fields in `exclude`: the node Hydra composes a group's YAML on."""
    def plain(value):
        if dataclasses.is_dataclass(value):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value) if f.init}
        if isinstance(value, (list, tuple)):
            return [plain(v) for v in value]
        if isinstance(value, Mapping):
            return {k: plain(v) for k, v in value.items()}
        return value

    return {k: v for k, v in plain(cls()).items() if k not in exclude}


def _plain(values):
    """OmegaConf containers -> resolved plain containers; anything else unchanged."""
    if type(values).__module__.startswith("omegaconf"):
        from omegaconf import OmegaConf

        if OmegaConf.is_config(values):
            return OmegaConf.to_container(values, resolve=True)
    return values


@functools.cache
def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


def _build(cls, values, where: str, base):
    if isinstance(values, cls):
        return values
    if values is None:
        values = {}
    if not isinstance(values, Mapping):
        raise ConfigError(f"{where or 'config'}: expected a mapping of {cls.__name__} fields, got {_show(values)}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(str(k) for k in values if k not in fields)
    if unknown:
        raise ConfigError(f"{where + ': ' if where else ''}unknown keys {', '.join(_join(where, k) for k in unknown)}; "
                          f"{cls.__name__} has {sorted(fields)}")
    hints = _hints(cls)
    kwargs = {} if base is None else {name: getattr(base, name) for name in fields}
    for name, value in values.items():
        default = kwargs.get(name) if base is not None else _default(fields[name])
        kwargs[name] = _convert(hints[name], value, _join(where, name), default)
    try:
        return cls(**kwargs)
    except ValueError as error:
        message = str(error)
        if not where or message.startswith(where):
            raise ConfigError(message) from None
        raise ConfigError(f"{where}.{message}" if message.split(":")[0].split(".")[0] in fields
                          else f"{where}: {message}") from None
    except TypeError as error:  # a required field without a value
        raise ConfigError(f"{where or cls.__name__}: {error}") from None


def _join(where: str, key) -> str:
    return f"{where}.{key}" if where else str(key)


def _default(field: dataclasses.Field):
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return None if field.default is dataclasses.MISSING else field.default


def _convert(kind, value, where: str, default):
    if kind is typing.Any or kind is object:
        return value
    origin = typing.get_origin(kind)
    args = typing.get_args(kind)
    if origin is typing.Union or origin is types.UnionType:
        if value is None:
            if type(None) in args:
                return None
            raise ConfigError(f"{where}: expected {_name(kind)}, got null")
        errors = []
        for option in (a for a in args if a is not type(None)):
            try:
                return _convert(option, value, where, default)
            except ConfigError as error:
                errors.append(error)
        options = [a for a in args if a is not type(None)]
        if len(options) == 1 and options[0] not in (bool, int, float, str):
            raise errors[0]  # a container's or a nested config's own message
        raise ConfigError(f"{where}: expected {_name(kind)}, got {_show(value)}")
    if origin is typing.Literal:
        if value in args:
            return value
        raise ConfigError(f"{where}: expected one of {list(args)}, got {_show(value)}")
    if dataclasses.is_dataclass(kind):
        return _build(kind, value, where, default if isinstance(default, kind) else None)
    if kind is type(None):
        if value is None:
            return None
        raise ConfigError(f"{where}: expected null, got {_show(value)}")
    if value is None:
        raise ConfigError(f"{where}: expected {_name(kind)}, got null")
    if kind is bool:
        if isinstance(value, bool):
            return value
        raise ConfigError(f"{where}: expected true or false, got {_show(value)}")
    if kind is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise ConfigError(f"{where}: expected an int, got {_show(value)}")
    if kind is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        raise ConfigError(f"{where}: expected a number, got {_show(value)}")
    if kind is str:
        if isinstance(value, str):
            return value
        raise ConfigError(f"{where}: expected a string, got {_show(value)}")
    if origin in (tuple, list) or kind in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list ({_name(kind)}), got {_show(value)}")
        if origin is tuple and args and not (len(args) == 2 and args[1] is Ellipsis):
            if len(value) != len(args):
                raise ConfigError(f"{where}: expected {len(args)} values ({_name(kind)}), got {len(value)}: "
                                  f"{list(value)!r}")
            items = [_convert(a, v, f"{where}[{i}]", None) for i, (a, v) in enumerate(zip(args, value))]
        else:
            item = args[0] if args else typing.Any
            items = [_convert(item, v, f"{where}[{i}]", None) for i, v in enumerate(value)]
        return list(items) if (origin or kind) is list else tuple(items)
    if origin in (dict, Mapping) or kind in (dict, Mapping) or origin is typing.Mapping:
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {_show(value)}")
        return dict(value)
    return value


def _name(kind) -> str:
    if isinstance(kind, type):
        return {"int": "an int", "float": "a number", "str": "a string", "bool": "true or false",
                "NoneType": "null"}.get(kind.__name__, kind.__name__)
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin is typing.Union or origin is types.UnionType:
        return " or ".join(_name(a) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_name(args[0])}"
        return "[" + ", ".join(_name(a) for a in args) + "]"
    return str(kind)


def _show(value) -> str:
    return f"{value!r} ({type(value).__name__})"
