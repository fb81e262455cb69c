"""The one-warning rule of every log writer (flight log, truth, tlog, live view).

A writer that hits an error (a full disk, a record it cannot encode, a server that stopped)
calls :meth:`WriteGuard.abandon` (or :meth:`WriteGuard.fail`): the first error is warned
once on the ``homing.fly`` logger, the writer releases its file and writes nothing more, and
the flight goes on.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

log = logging.getLogger("homing.fly")


class Closable(Protocol):
    def close(self) -> None: ...


class WriteGuard:
    """The one-warning rule: the first error disables the writer and warns once."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.failed: str | None = None

    def fail(self, exc: BaseException) -> None:
        """Record the first error and warn about it (later ones are silent)."""
        if self.failed is None:
            self.failed = f"{type(exc).__name__}: {exc}"
            log.warning("flight log %s: write failed (%s); the log ends here, the flight goes on",
                        self.path, self.failed)

    @staticmethod
    def quietly(release: Callable[[], object]) -> None:
        """Release what failed (close a file); its own error was already warned about."""
        with contextlib.suppress(Exception):
            release()

    def abandon(self, exc: BaseException, f: Closable | None) -> None:
        """``exc`` ended the writer: warn once, close ``f`` quietly."""
        self.fail(exc)
        if f is not None:
            self.quietly(f.close)

    def close(self, f: Closable | None) -> None:
        """The writer's normal end: close ``f``; an error in it is the one warning."""
        if f is None:
            return
        try:
            f.close()
        except OSError as exc:
            self.fail(exc)
