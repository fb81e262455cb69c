"""The one-warning rule of every log writer (flight log, truth, tlog)."""

from __future__ import annotations

import logging
from pathlib import Path

log = logging.getLogger("homing.fly")


class WriteGuard:
    """The one-warning rule: the first OSError disables the sink and warns once."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.failed: str | None = None

    def fail(self, exc: BaseException) -> None:
        if self.failed is None:
            self.failed = f"{type(exc).__name__}: {exc}"
            log.warning("flight log %s: write failed (%s); the log ends here, the flight goes on",
                        self.path, self.failed)
