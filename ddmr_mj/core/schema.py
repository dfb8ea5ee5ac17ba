"""The machinery behind the configuration: typed, nested, frozen dataclasses, read and written as JSON.

A configuration is a frozen dataclass whose fields are numbers, strings, booleans, tuples of
those, ``None``-able versions of them, or other such dataclasses (nested like the thing they
configure). Every field is declared with :func:`setting`, which carries its help text and, for
the few fields that have one, a short command-line flag. This module gives them

* :func:`to_dict` / :func:`from_dict`: JSON-ready dictionaries, read back strictly (an unknown or
  mistyped field is a one-line :class:`DdmrError` naming its dotted path);
* :func:`with_overrides`: new values for fields named by dotted path (``outer.alpha``), from
  Python values or from command-line text;
* :func:`leaves`: every field by dotted path, with its type, default and help (the CLI is built
  from it).

Each dataclass validates itself in ``__post_init__``, so a configuration that exists is valid.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Iterator
from typing import Any

from ddmr_mj.core.errors import DdmrError

_NONE_WORDS = ("none", "null", "")
_BOOL_WORDS = {"true": True, "1": True, "yes": True, "false": False, "0": False, "no": False}


def setting(default: Any, help: str, *, flag: str | None = None, repeat: bool = False) -> Any:
    """A configuration field with its default, its help text and optionally a short CLI flag.

    ``repeat`` makes the flag take one element per use (``--start A --start B``) for a field that
    holds a tuple of tuples.
    """
    return dataclasses.field(default=default, metadata={"help": help, "flag": flag, "repeat": repeat})


@dataclasses.dataclass(frozen=True)
class Leaf:
    """One field of a configuration, by its dotted path."""

    path: str
    type: Any
    default: Any
    help: str
    flag: str | None
    repeat: bool


def _hints(cls) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def leaves(cls, prefix: str = "") -> Iterator[Leaf]:
    """Every non-dataclass field of configuration class ``cls``, depth first, with its default."""
    hints = _hints(cls)
    defaults = cls()
    for field in dataclasses.fields(cls):
        kind = hints[field.name]
        path = prefix + field.name
        if dataclasses.is_dataclass(kind):
            yield from leaves(kind, path + ".")
        else:
            meta = field.metadata
            yield Leaf(
                path,
                kind,
                getattr(defaults, field.name),
                meta.get("help", ""),
                meta.get("flag"),
                meta.get("repeat", False),
            )


def to_dict(config) -> dict:
    """The configuration as plain JSON-ready values (tuples become lists)."""

    def plain(value):
        if dataclasses.is_dataclass(value):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, tuple):
            return [plain(v) for v in value]
        return value

    return plain(config)


def from_dict(cls, data: Any, path: str = ""):
    """Build configuration class ``cls`` from ``data``; missing fields keep their defaults.

    Raises:
        DdmrError: a field that ``cls`` does not have, a value of the wrong type, or a value the
            dataclass's own validation refuses.
    """
    where = path.rstrip(".") or "config"
    if not isinstance(data, dict):
        raise DdmrError(f"{where} must be a table of fields, got {data!r}")
    hints = _hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = [key for key in data if key not in names]
    if unknown:
        raise DdmrError(f"unknown config field {path + unknown[0]!r}; {where} has {', '.join(names)}")
    values = {name: coerce(hints[name], data[name], path + name) for name in names if name in data}
    return cls(**values)


def with_overrides(config, overrides: dict[str, Any]):
    """A copy of ``config`` with the fields named by dotted path set; values may be CLI text.

    All overrides of one section are applied together, so a check that relates two fields
    (``converge_by`` within ``feasible.duration``) sees their final values.
    """
    tree: dict = {}
    for dotted, value in overrides.items():
        node, parts = tree, dotted.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise DdmrError(f"config field {dotted!r} is set twice")
        node[parts[-1]] = value
    return _apply(config, tree, "")


def _apply(config, tree: dict, prefix: str):
    names = [f.name for f in dataclasses.fields(config)]
    hints = _hints(type(config))
    changes = {}
    for head, value in tree.items():
        if head not in names:
            where = prefix.rstrip(".") or "config"
            raise DdmrError(f"unknown config field {prefix + head!r}; {where} has {', '.join(names)}")
        kind = hints[head]
        if isinstance(value, dict) and dataclasses.is_dataclass(kind):
            changes[head] = _apply(getattr(config, head), value, prefix + head + ".")
        elif isinstance(value, dict):
            raise DdmrError(f"config field {prefix + head!r} has no field {next(iter(value))!r}")
        elif dataclasses.is_dataclass(kind):
            raise DdmrError(f"config field {prefix + head!r} is a section; name one of its fields")
        else:
            changes[head] = coerce(kind, value, prefix + head)
    return dataclasses.replace(config, **changes)


def coerce(kind, value, path: str):
    """``value`` (a JSON value, or command-line text) as type ``kind``; a mismatch names ``path``."""
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        if value is None or (isinstance(value, str) and value.strip().lower() in _NONE_WORDS):
            return None
        return coerce(inner[0], value, path)
    if dataclasses.is_dataclass(kind):
        return from_dict(kind, value, path + ".")
    if origin is tuple:
        return _coerce_tuple(args, value, path)
    if kind is bool:
        if isinstance(value, str) and value.strip().lower() in _BOOL_WORDS:
            return _BOOL_WORDS[value.strip().lower()]
        if isinstance(value, bool):
            return value
        raise DdmrError(f"{path} must be true or false, got {value!r}")
    if kind is int:
        return _coerce_int(value, path)
    if kind is float:
        return _coerce_float(value, path)
    if kind is str:
        if not isinstance(value, str):
            raise DdmrError(f"{path} must be text, got {value!r}")
        return value
    raise TypeError(f"configuration field {path} has a type the schema cannot read: {kind!r}")


def _coerce_tuple(args, value, path: str) -> tuple:
    if isinstance(value, str):
        separator = ";" if args and typing.get_origin(args[0]) is tuple else ","
        value = [part.strip() for part in value.split(separator)] if value.strip() else []
    if not isinstance(value, (list, tuple)):
        raise DdmrError(f"{path} must be a list, got {value!r}")
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(coerce(args[0], v, f"{path}[{i}]") for i, v in enumerate(value))
    if len(value) != len(args):
        raise DdmrError(f"{path} takes {len(args)} values, got {len(value)}: {value!r}")
    return tuple(coerce(a, v, f"{path}[{i}]") for i, (a, v) in enumerate(zip(args, value)))


def _coerce_int(value, path: str) -> int:
    if isinstance(value, str):
        try:
            return int(value.strip())
        except ValueError:
            raise DdmrError(f"{path} must be a whole number, got {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, int):
        raise DdmrError(f"{path} must be a whole number, got {value!r}")
    return value


def _coerce_float(value, path: str) -> float:
    if isinstance(value, str):
        try:
            value = float(value.strip())
        except ValueError:
            raise DdmrError(f"{path} must be a number, got {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise DdmrError(f"{path} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise DdmrError(f"{path} must be a finite number, got {value!r}")
    return float(value)
