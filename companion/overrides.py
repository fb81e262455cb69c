"""Per-vehicle values on the command line: ``--set KEY=VALUE`` (and the named flags such as
``homing fly --mavlink URL``) applied to a file's mapping before it is validated.

``KEY`` is a dotted path into the file (``control.accel_gain``, ``zenoh.connect``); ``VALUE``
is read as YAML, so ``4``, ``true``, ``[tcp/127.0.0.1:7447]`` and ``udpin:127.0.0.1:14550`` mean
what they would mean in the file. The result goes through the file's own validation, and an
error about an overridden key names the flag rather than the file::

    homing fly: --set control.accel_gain=fast: expected a number, got 'str'
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import yaml

from companion.errors import ConfigError

T = TypeVar("T")


@dataclass(frozen=True, slots=True)
class Override:
    """One value set from the command line: the dotted key, the value, the flag as typed."""

    key: str
    value: Any
    flag: str


def parse_set(text: str, flag: str = "--set") -> Override:
    """``KEY=VALUE`` -> :class:`Override` (the value read as YAML).

    Raises
    ------
    ConfigError
        No ``=``, an empty key or key part, or a value that is not YAML.
    """
    key, sep, value = text.partition("=")
    key = key.strip()
    shown = f"{flag} {text}"
    if not sep or not key:
        raise ConfigError(f"{shown}: expected KEY=VALUE, e.g. control.accel_gain=4")
    if any(not part for part in key.split(".")):
        raise ConfigError(f"{shown}: {key!r} is not a dotted key like control.accel_gain")
    try:
        parsed = yaml.safe_load(value) if value.strip() else None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{shown}: the value is not valid YAML "
                          f"({getattr(exc, 'problem', None) or exc})") from None
    if parsed is None and value.strip() not in ("null", "~"):
        raise ConfigError(f"{shown}: no value after '=' (write null for none)")
    return Override(key, parsed, shown)


def apply(raw: dict[str, Any], overrides: list[Override]) -> dict[str, Any]:
    """A deep copy of ``raw`` with every override set (missing sections are created).

    Raises
    ------
    ConfigError
        A key goes through a value that is not a mapping (``control.accel_gain.x``).
    """
    out = copy.deepcopy(raw)
    for ov in overrides:
        node = out
        parts = ov.key.split(".")
        for n, part in enumerate(parts[:-1]):
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(f"{ov.flag}: {'.'.join(parts[: n + 1])} is not a section "
                                  "of keys")
            node = child
        node[parts[-1]] = ov.value
    return out


def nested(overrides: list[Override]) -> dict[str, Any]:
    """The overrides as one nested mapping (for merging into a file later)."""
    return apply({}, overrides)


def _about(message: str, source: str, key: str) -> str | None:
    """The reason of ``source: KEY...: reason`` when its key is ``key`` or inside it."""
    head = f"{source}: "
    if not message.startswith(head):
        return None
    rest = message[len(head):]
    where, sep, reason = rest.partition(": ")
    if sep and (where == key or where.startswith((f"{key}.", f"{key}["))):
        inner = where[len(key):].lstrip(".")
        # A list flag (--connect A --connect B) names its value in the reason: no index.
        return f"{inner}: {reason}" if inner and not inner.startswith("[") else reason
    return None


def validated(build: Callable[[dict[str, Any]], T], raw: dict[str, Any], source: str,
              overrides: list[Override]) -> T:
    """``build(apply(raw, overrides))``; a ConfigError about an overridden key is re-raised
    naming its flag (``--set control.accel_gain=fast: expected a number``)."""
    try:
        return build(apply(raw, overrides))
    except ConfigError as exc:
        message = str(exc)
        for ov in reversed(overrides):  # the last flag for a key is the one that counts
            reason = _about(message, source, ov.key)
            if reason is not None:
                raise ConfigError(f"{ov.flag}: {reason}") from None
        raise
