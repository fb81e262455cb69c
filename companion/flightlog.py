"""The JSONL flight log (kept for scripts that import it): see :mod:`companion.logs.jsonl`
for the format and :mod:`companion.logs.sink` for the MCAP one and :func:`open_log`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from companion.logs.jsonl import JsonlSink, plain
from companion.logs.sink import NullSink

_plain = plain


class FlightLog:
    """A JSONL log at ``path``, or none (``path`` None)."""

    def __init__(self, path: Path | None) -> None:
        self._sink: JsonlSink | NullSink = JsonlSink(path) if path is not None else NullSink()

    def write(self, kind: str, record: dict[str, Any]) -> None:
        if isinstance(self._sink, JsonlSink):
            self._sink.write(kind, record)

    def header(self, info: dict[str, Any]) -> None:
        self._sink.header(info)

    def tick(self, record: dict[str, Any]) -> None:
        self._sink.tick(record)

    def event(self, event: str, **details: Any) -> None:
        self._sink.event(event, **details)

    def close(self) -> None:
        self._sink.close()
