"""The typed-dataclass codec of the configs: values coerced to their fields' real types.

Generic over frozen dataclasses whose fields are annotated with bool, int, float (finite), str,
``Literal[...]``, unions, ``tuple[X, ...]``, ``dict[str, Any]``, ``Any`` or a nested dataclass
(a section): ``from_dict`` builds one from a mapping, refusing unknown keys; ``coerce``
converts one value or raises ``ConfigError`` naming the setting. ``ovde.config`` holds the
schema (``Config`` and its sections) and uses it; so do extensions' settings
(``section_from_dict``). Standard library only.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import types
import typing
from typing import Any, Literal

from ovde.errors import ConfigError

_HINTS: dict[type, dict[str, Any]] = {}


def field_types(cls: type) -> dict[str, Any]:
    """The real (evaluated) field types of a config dataclass, cached."""
    if cls not in _HINTS:
        _HINTS[cls] = typing.get_type_hints(cls)
    return _HINTS[cls]


def nested_sections(cls: type) -> dict[str, type]:
    """``{field: config class}`` of the dataclass-typed fields of ``cls`` (Config's ``ovd``,
    ``oac``, ``rnd``): derived from the annotations, so a new section is one field."""
    return {n: t for n, t in field_types(cls).items()
            if isinstance(t, type) and dataclasses.is_dataclass(t)}


def type_name(t: Any) -> str:
    if typing.get_origin(t) is Literal:
        return " or ".join(repr(a) for a in typing.get_args(t))
    if t is type(None):
        return "null"
    return getattr(t, "__name__", None) or str(t).replace("typing.", "")


def coerce(name: str, typ: Any, value: Any) -> Any:
    """Convert ``value`` to the real type ``typ`` (from ``typing.get_type_hints``) or raise
    ConfigError naming the setting.

    Handles bool, int, float (finite), str, ``Literal[...]``, unions (``float | str``,
    ``X | None``), ``tuple[int, ...]``, ``dict[str, Any]`` and ``Any``; any other annotation is
    a TypeError (a programming error, pinned by a test over every field), never a pass-through.
    """
    bad = ConfigError(f"{name}={value!r}: expected {type_name(typ)}")
    origin, args = typing.get_origin(typ), typing.get_args(typ)
    if typ is Any:
        return value
    if typ is type(None):
        if value is None:
            return None
        raise bad
    if typ is bool:
        if isinstance(value, bool):
            return value
        raise bad
    if typ is int:
        if isinstance(value, bool):
            raise bad
        if isinstance(value, int):
            return value
        if isinstance(value, numbers.Integral):  # e.g. numpy.int64 from np.arange
            return int(value)
        if isinstance(value, numbers.Real) and math.isfinite(value) \
                and float(value).is_integer():
            return int(float(value))
        raise bad
    if typ is float:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise bad
        if type(value) is float and math.isfinite(value):
            return value
        v = float(value)
        if not math.isfinite(v):
            raise ConfigError(f"{name}={value!r}: must be finite")
        return v
    if typ is str:
        if isinstance(value, str):
            return value
        raise bad
    if origin is Literal:
        if isinstance(value, str) and value in args:
            return value
        raise ConfigError(f"{name}={value!r}: must be {type_name(typ)}")
    if origin in (typing.Union, types.UnionType):
        errors = []
        for arm in args:
            try:
                return coerce(name, arm, value)
            except ConfigError as exc:
                errors.append(exc)
        if any("finite" in str(e) for e in errors):
            raise next(e for e in errors if "finite" in str(e))
        raise ConfigError(f"{name}={value!r}: expected "
                          f"{' or '.join(type_name(a) for a in args)}")
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            items = [value] if not isinstance(value, (list, tuple)) else list(value)
            try:
                return tuple(coerce(name, args[0], v) for v in items)
            except ConfigError:
                raise ConfigError(f"{name}={value!r}: expected a list of "
                                  f"{type_name(args[0])}") from None
        raise TypeError(f"config field {name}: unsupported annotation {typ!r}")
    if origin is dict:
        if isinstance(value, dict) and all(isinstance(k, str) for k in value):
            return dict(value)
        raise ConfigError(f"{name}={value!r}: expected a mapping")
    raise TypeError(f"config field {name}: unsupported annotation {typ!r}")


def coerce_section(name: str, cls: type, value: Any) -> Any:
    """A nested section (``ovd``, ``oac``, ``rnd``) with each field coerced; a mapping is
    read as the section (``Config(ovd={"beta": 2.0})``)."""
    if isinstance(value, dict):
        return from_dict(cls, value, prefix=f"{name}.")
    if not isinstance(value, cls):
        raise ConfigError(f"{name}={value!r}: expected {cls.__name__} or a mapping")
    changed = {}
    for f, typ in field_types(cls).items():
        v = getattr(value, f)
        new = (coerce_section(f"{name}.{f}", typ, v) if isinstance(typ, type)
               and dataclasses.is_dataclass(typ) else coerce(f"{name}.{f}", typ, v))
        if new is not v:
            changed[f] = new
    return dataclasses.replace(value, **changed) if changed else value  # type: ignore[type-var]


def from_dict(cls: type, data: dict[str, Any], prefix: str) -> Any:
    if not isinstance(data, dict):
        raise ConfigError(f"{prefix.rstrip('.') or 'config'}={data!r}: expected a mapping")
    hints = field_types(cls)
    for key in data:
        if key not in hints:
            raise ConfigError(f"{prefix}{key}={data[key]!r}: unknown setting {prefix + key!r}")
    kwargs: dict[str, Any] = {}
    for name, typ in hints.items():
        if name not in data:
            continue
        value = data[name]
        if dataclasses.is_dataclass(typ):
            kwargs[name] = from_dict(typ, value, prefix=f"{prefix}{name}.")  # type: ignore[arg-type]
        else:
            kwargs[name] = coerce(prefix + name, typ, value)
    return cls(**kwargs)


def section_from_dict(cls: type, data: dict[str, Any], prefix: str) -> Any:
    """An extension's settings (``Config.extensions[key]``) as its config class, checked."""
    return from_dict(cls, data, prefix)


def merge_settings(base: dict[str, Any], over: dict[str, Any],
                   replace: tuple[str, ...] = ("env_kwargs",)) -> dict[str, Any]:
    """``over`` on top of ``base``; nested sections are merged key by key, except the keys in
    ``replace``, which ``over`` replaces whole (a preset's or config file's ``env_kwargs`` are
    the env's arguments, not additions to another env's)."""
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict) and k not in replace:
            out[k] = merge_settings(out[k], v, replace)
        else:
            out[k] = v
    return out


def tuples_to_lists(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: tuples_to_lists(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [tuples_to_lists(v) for v in obj]
    return obj
