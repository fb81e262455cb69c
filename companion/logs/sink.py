"""The log-sink interface the companion writes to, and :func:`open_log` that picks one.

A sink takes one record per control tick and one per event (:class:`LogSink`); the
records are plain dicts of numbers, strings, numpy arrays and nested lists (the tick's
keys are listed in :mod:`companion.logs.jsonl`). A sink never raises out of
:meth:`LogSink.tick` or :meth:`LogSink.event` on a write error (a full disk): it warns
once on the ``homing.fly`` logger and stops logging, and the flight goes on.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

from companion.errors import ConfigError

log = logging.getLogger("homing.fly")

SUFFIXES = (".jsonl", ".mcap")


class LogSink(Protocol):
    """Where the companion's flight record goes."""

    def header(self, info: dict[str, Any]) -> None:
        """Once, before the first tick: the mission's landmark ids, home bearings (NED unit
        rows), camera FOV (deg), control rate (Hz) and source file."""

    def tick(self, record: dict[str, Any]) -> None:
        """One control tick (``t`` in UNIX seconds)."""

    def event(self, event: str, **details: Any) -> None:
        """One event (``state``, ``mode_request``, ``start``, ``stop``, ...) with ``t``."""

    def close(self) -> None:
        """Finish the file (an MCAP summary); safe to call twice."""


class NullSink:
    """No log (``--log`` not given)."""

    def header(self, info: dict[str, Any]) -> None:
        return None

    def tick(self, record: dict[str, Any]) -> None:
        return None

    def event(self, event: str, **details: Any) -> None:
        return None

    def close(self) -> None:
        return None


class FanOut:
    """Several sinks at once (``--log a.jsonl --log b.mcap``)."""

    def __init__(self, sinks: Sequence[LogSink]) -> None:
        self.sinks = list(sinks)

    def header(self, info: dict[str, Any]) -> None:
        for s in self.sinks:
            s.header(info)

    def tick(self, record: dict[str, Any]) -> None:
        for s in self.sinks:
            s.tick(record)

    def event(self, event: str, **details: Any) -> None:
        for s in self.sinks:
            s.event(event, **details)

    def close(self) -> None:
        for s in self.sinks:
            s.close()


def log_format(path: Path, flag: str = "--log") -> str:
    """``"jsonl"`` or ``"mcap"`` from the suffix; ConfigError naming the flag otherwise."""
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise ConfigError(f"{flag} {path}: unknown log format {suffix or '(no suffix)'!r} "
                          f"(expected {' or '.join(SUFFIXES)})")
    return suffix[1:]


def open_sink(path: Path) -> LogSink:
    """One sink for ``path``, by its suffix (the file is created; ConfigError if it cannot be)."""
    fmt = log_format(path)
    try:
        if fmt == "mcap":
            from companion.logs.mcap_sink import McapSink  # noqa: PLC0415

            return McapSink(path)
        from companion.logs.jsonl import JsonlSink  # noqa: PLC0415

        return JsonlSink(path)
    except OSError as exc:
        raise ConfigError(f"--log {path}: cannot create the log: {exc.strerror or exc}") from exc


def open_log(paths: Path | Sequence[Path] | None, live: str | None = None) -> LogSink:
    """The sink for ``homing fly --log`` (none, one file, or several) and ``--foxglove``
    (``live``: ``[HOST:]PORT``, the live view of :mod:`companion.logs.live`)."""
    if isinstance(paths, Path):
        paths = [paths]
    sinks = [open_sink(p) for p in paths or []]
    if live is not None:
        try:
            from companion.logs.live import serve  # noqa: PLC0415

            sinks.append(serve(live, "homing fly"))
        except BaseException:
            FanOut(sinks).close()
            raise
    if not sinks:
        return NullSink()
    return sinks[0] if len(sinks) == 1 else FanOut(sinks)
