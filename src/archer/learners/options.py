"""The one typed parser of hyper-parameters: Python keywords, ``--option KEY=VALUE`` and TOML.

A learner's hyper-parameters are the fields of its frozen ``Config`` dataclass. Whatever the
source, every value goes through :func:`make_config`, which converts it by the field's
annotation and refuses anything else with a message naming the field, the value and the type
it expects:

- ``bool``: a bool, or the text ``true`` / ``false`` (any case); nothing else (not ``"no"``,
  not ``1``), since ``bool("false")`` is true;
- ``int``: an integer (not a bool), or the text of one;
- ``float``: an integer or a float (not a bool), or the text of a number;
- ``X | None``: ``None`` or the text ``none`` / ``null``, else as ``X``; ``X | Y``: as the
  first of them that takes the value (``float | tuple[float, ...]``: ``30`` is a number,
  ``-inf,0`` a tuple), else as it is, for the config's own checks;
- ``tuple[X, ...]`` / ``tuple[X, Y]``: a list or tuple (or comma-separated text) of such values;
- ``str``: a string; any other annotation: the value as it is.

An unknown field is refused with the list of the valid ones. A config built directly, not
through :func:`make_config`, checks its fields in its ``__post_init__`` with
:func:`check_fields`: the same types, but no text for a field that is not a string.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

import numpy as np

from archer._validation import short

C = TypeVar("C")
_TEXT_BOOLS = {"true": True, "false": False}
_TEXT_NONE = ("none", "null")


def make_config(config_cls: type[C], options: Mapping[str, Any]) -> C:
    """Build ``config_cls`` (a dataclass) from ``options``, each converted by its field's type.

    Raises:
        TypeError: an unknown field (the message lists the valid ones), or a value of the
            wrong type (naming the field, the value and the expected type).
        ValueError: what the config's own checks refuse (``__post_init__``).
    """
    if not dataclasses.is_dataclass(config_cls):
        return config_cls(**options)
    fields = [f.name for f in dataclasses.fields(config_cls) if f.init]
    unknown = sorted(set(options) - set(fields))
    if unknown:
        raise TypeError(
            f"{config_cls.__name__} has no field {unknown[0]!r}; valid fields: {', '.join(fields)}"
        )
    hints = _hints(config_cls)
    values = {
        key: convert(value, hints.get(key, Any), f"{config_cls.__name__}.{key}")
        for key, value in options.items()
    }
    return config_cls(**values)


def check_fields(config: Any) -> None:
    """Check (and coerce, an int to a float) every field of the frozen dataclass ``config``
    by its annotation, as :func:`make_config` does; text is refused for a field that is not a
    string (``ARCHERConfig(tie_break="false")``: text is read only by :func:`make_config`).

    Raises:
        TypeError: a value of the wrong type, naming the field, the value and the type.
    """
    cls = type(config)
    hints = _hints(cls)
    for field in dataclasses.fields(config):
        kind, value = hints.get(field.name, Any), getattr(config, field.name)
        name = f"{cls.__name__}.{field.name}"
        if _holds_text(value) and not _takes_text(kind):
            raise TypeError(
                f"{name} must be {_expected(kind)}, got the text {short(value)}; text is "
                "converted only by make_config (and --option, TOML)"
            )
        object.__setattr__(config, field.name, convert(value, kind, name))


_HINTS: dict[type, dict[str, Any]] = {}


def _hints(cls: type) -> dict[str, Any]:
    """The resolved field annotations of ``cls`` (empty where one cannot be resolved: its
    values are then taken as given); resolved once per class."""
    if cls not in _HINTS:
        try:
            _HINTS[cls] = typing.get_type_hints(cls)
        except Exception:
            _HINTS[cls] = {}
    return _HINTS[cls]


def _holds_text(value: Any) -> bool:
    if isinstance(value, str):
        return True
    return isinstance(value, list | tuple) and any(_holds_text(v) for v in value)


def _takes_text(kind: Any) -> bool:
    if kind is str or kind is Any:
        return True
    return any(_takes_text(a) for a in typing.get_args(kind) if a is not Ellipsis)


def _expected(kind: Any) -> str:
    names = {bool: "a boolean", int: "an integer", float: "a number"}
    plural = {bool: "booleans", int: "integers", float: "numbers"}
    args = typing.get_args(kind)
    if typing.get_origin(kind) is tuple and len(args) == 2 and args[1] is Ellipsis:
        return f"a list of {plural.get(args[0], 'values')}"
    return names.get(kind, f"of type {getattr(kind, '__name__', kind)}")


def convert(value: Any, kind: Any, name: str) -> Any:
    """``value`` converted to the annotation ``kind`` (module docstring), naming ``name``."""
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin in (typing.Union, types.UnionType):
        if value is None or (isinstance(value, str) and value.strip().lower() in _TEXT_NONE):
            if type(None) in args:
                return None
        rest = [a for a in args if a is not type(None)]
        for kind in rest:  # the first alternative that takes the value
            try:
                return convert(value, kind, name)
            except TypeError:
                continue
        if isinstance(value, str):
            expected = " or ".join(_expected(k) for k in rest)
            raise TypeError(f"{name} must be {expected}, got {short(value)}")
        return value  # none takes it: the config's own checks name what is wrong with it
    if origin is tuple:
        return _tuple(value, args, name)
    if kind is bool:
        return _bool(value, name)
    if kind is int:
        return _int(value, name)
    if kind is float:
        return _float(value, name)
    if kind is str and not isinstance(value, str):
        raise TypeError(f"{name} must be a string, got {short(value)}")
    return value


def _bool(value: Any, name: str) -> bool:
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, str) and value.strip().lower() in _TEXT_BOOLS:
        return _TEXT_BOOLS[value.strip().lower()]
    raise TypeError(f"{name} must be a boolean (true or false), got {short(value)}")


def _int(value: Any, name: str) -> int:
    if isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_):
        return int(value)
    if isinstance(value, str):
        try:
            return int(value.strip())
        except ValueError:
            pass
    raise TypeError(f"{name} must be an integer, got {short(value)}")


def _float(value: Any, name: str) -> float:
    if isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    ):
        return float(value)
    if isinstance(value, str):
        try:
            return float(value.strip())
        except ValueError:
            pass
    raise TypeError(f"{name} must be a number, got {short(value)}")


def _tuple(value: Any, args: tuple[Any, ...], name: str) -> tuple[Any, ...]:
    items = [p for p in value.split(",") if p.strip()] if isinstance(value, str) else value
    if not isinstance(items, list | tuple):
        raise TypeError(f"{name} must be a list of values, got {short(value)}")
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(convert(v, args[0], f"{name}[{i}]") for i, v in enumerate(items))
    if args and len(items) != len(args):
        raise TypeError(f"{name} must have {len(args)} values, got {short(value)}")
    kinds = args or (Any,) * len(items)
    return tuple(
        convert(v, k, f"{name}[{i}]") for i, (v, k) in enumerate(zip(items, kinds, strict=True))
    )
