"""YAML file -> typed, frozen msgspec Struct, with one-line errors.

Every configuration file of the project (mission, world, bench) goes through
:func:`decode_mapping`, so every file gets the same error shape::

    configs/missions/x.yaml: control.max_accel: expected a number, got 'fast'
    configs/missions/x.yaml: field.termnal: unknown key (did you mean 'terminal'?)

msgspec does the type checking and unknown-field rejection; this module only
turns its ``ValidationError`` into a :class:`~companion.errors.ConfigError`
that names the file, the dotted key path and the reason, and adds the nearest
valid key for a typo.
"""

from __future__ import annotations

import difflib
import math
import re
import typing
from pathlib import Path
from typing import Any, TypeVar

import msgspec
import yaml

from companion.errors import ConfigError

T = TypeVar("T", bound=msgspec.Struct)

_PATH_RE = re.compile(r" - at `\$(?P<path>[^`]*)`$")
_UNKNOWN_RE = re.compile(r"^Object contains unknown field `(?P<name>[^`]*)`")


def one_line(text: str) -> str:
    """``text`` with its control characters escaped (a newline in a file name or a key must
    not split the one-line error)."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def read_yaml(path: Path) -> dict[str, Any]:
    """Read a YAML file whose top level must be a mapping.

    Raises
    ------
    ConfigError
        The file is missing, unreadable (or its name is not a valid path), not YAML, nested
        too deeply for the parser, or not a mapping.
    """
    name = one_line(str(path))
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{name}: cannot read: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{name}: not UTF-8 text") from exc
    except ValueError as exc:  # a NUL byte in the name
        raise ConfigError(f"{name}: cannot read: {exc}") from exc
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        problem = getattr(exc, "problem", None) or "invalid YAML"
        raise ConfigError(f"{name}: not valid YAML{where}: {one_line(problem)}") from exc
    except RecursionError:
        raise ConfigError(f"{name}: not valid YAML: nested too deeply") from None
    except (ValueError, TypeError, IndexError, KeyError, OverflowError) as exc:
        # PyYAML's constructors of explicit tags fail so on bad values ('!!float ;').
        raise ConfigError(f"{name}: not valid YAML: cannot build a value: "
                          f"{one_line(str(exc))}") from None
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise ConfigError(f"{name}: top level must be a mapping of keys, got {type(raw).__name__}")
    return raw


def _non_finite(value: Any, path: str) -> tuple[str, float] | None:
    """The dotted key and value of the first NaN or infinite number in a decoded Struct."""
    if isinstance(value, float):
        return None if math.isfinite(value) else (path, value)
    items: Any = ()
    if isinstance(value, msgspec.Struct):
        items = ((f"{path}.{k}" if path else k, getattr(value, k))
                 for k in value.__struct_fields__)
    elif isinstance(value, list | tuple):
        items = ((f"{path}[{i}]", v) for i, v in enumerate(value))
    elif isinstance(value, dict):
        items = ((f"{path}.{k}" if path else str(k), v) for k, v in value.items())
    for key, item in items:
        found = _non_finite(item, key)
        if found is not None:
            return found
    return None


def _dotted(path: str) -> str:
    """Turn msgspec's ``.a.b[0]`` into ``a.b[0]``; an empty path is the top level."""
    return path.lstrip(".") or "(top level)"


def _struct_at(root: type[msgspec.Struct], dotted: str) -> type[msgspec.Struct] | None:
    """The Struct type found by following ``dotted`` field names from ``root``."""
    current: Any = root
    for part in filter(None, re.split(r"\.|\[\d+\]", dotted)):
        if not (isinstance(current, type) and issubclass(current, msgspec.Struct)):
            return None
        hints = typing.get_type_hints(current)
        current = _unwrap(hints.get(part))
    if isinstance(current, type) and issubclass(current, msgspec.Struct):
        return current
    return None


def _unwrap(tp: Any) -> Any:
    """The Struct inside ``X | None`` or ``dict[str, X]``, else ``tp``."""
    for arg in typing.get_args(tp) or ():
        if isinstance(arg, type) and issubclass(arg, msgspec.Struct):
            return arg
    return tp


def _describe(message: str) -> str:
    """Reword msgspec's messages for people editing YAML."""
    message = message.replace("Expected `float`", "expected a number")
    message = message.replace("Expected `int`", "expected an integer")
    message = message.replace("Expected `str`", "expected a string")
    message = message.replace("Expected `bool`", "expected true or false")
    message = message.replace("Expected `array`", "expected a list")
    message = message.replace("Expected `object`", "expected a mapping")
    message = message.replace("`", "'")
    return message[0].lower() + message[1:] if message else message


def decode_mapping(raw: dict[str, Any], kind: type[T], source: str) -> T:
    """Validate ``raw`` (from YAML) into ``kind``.

    Parameters
    ----------
    raw
        The mapping read from the file (possibly with overrides merged in).
    kind
        A frozen msgspec Struct with ``forbid_unknown_fields=True``.
    source
        The file name to put at the head of an error message.

    Raises
    ------
    ConfigError
        One line: ``source: key.path: reason``.
    """
    try:
        decoded = msgspec.convert(raw, kind, strict=False)
    except msgspec.ValidationError as exc:
        text = str(exc)
        match = _PATH_RE.search(text)
        path = match.group("path") if match else ""
        reason = text[: match.start()] if match else text
        unknown = _UNKNOWN_RE.match(reason)
        if unknown:
            name = unknown.group("name")
            key = f"{_dotted(path)}.{name}" if path else name
            hint = ""
            owner = _struct_at(kind, _dotted(path)) if path else kind
            if owner is not None:
                close = difflib.get_close_matches(name, owner.__struct_fields__, n=1, cutoff=0.5)
                if close:
                    hint = f" (did you mean '{close[0]}'?)"
                else:
                    hint = f" (valid keys: {', '.join(owner.__struct_fields__)})"
            raise ConfigError(one_line(f"{source}: {key}: unknown key{hint}")) from exc
        raise ConfigError(one_line(f"{source}: {_dotted(path)}: {_describe(reason)}")) from exc
    # Every number of every file is a finite one: msgspec's ranges let .inf through (gt=0),
    # and an infinite timeout or rate would be taken at its word.
    bad = _non_finite(decoded, "")
    if bad is not None:
        raise ConfigError(one_line(f"{source}: {bad[0]}: expected a finite number, got {bad[1]}"))
    return decoded


def fail(source: str, key: str, reason: str) -> typing.NoReturn:
    """Raise the project's one-line config error for a semantic check."""
    raise ConfigError(one_line(f"{source}: {key}: {reason}"))
