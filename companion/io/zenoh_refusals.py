"""Refused Zenoh connections, counted: the peers that tried to reach this process's listening
endpoints and failed its TLS handshake or its user-password check.

Zenoh refuses them inside its transport, and zenoh-python 1.x has no event or counter for
them: the only trace is a line of Zenoh's own log, which Zenoh writes to the process's
standard output (file descriptor 1) from its own threads. So :class:`RefusalTap` enables
exactly those lines (:data:`TARGETS`), puts a pipe in front of file descriptor 1 and reads it
from a thread of its own: a refusal line is counted (:attr:`RefusalTap.refused`) and told once
per :data:`WARN_EVERY_S` on the process's log (stderr); every other line goes on to the real
standard output unchanged, so what a user prints or asks of Zenoh (``RUST_LOG``) still shows.

What counts (the accepting side only, so this process's own refused attempts to connect out
are not counted):

- ``zenoh_link_tls::unicast`` at WARN or ERROR: a TLS handshake on a ``tls/`` listener that
  failed (no certificate, one another CA signed, plain ``tcp/`` to a ``tls/`` port);
- ``zenoh_transport::unicast::establishment::accept``, any line but a new link accepted: a
  session that failed to establish (``Invalid password``, ``Invalid user``, credentials
  missing, ...).

Each attempt counts: a refused peer retries, every 0.1-1 s. Used by ``homing fly`` (and only
where its ``zenoh`` section sets up TLS or user-password authentication: with neither there
is nothing to refuse). With ``RUST_LOG`` set, its directives come first and these targets'
levels are added after them.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import sys
import threading
import time
from typing import Any

import zenoh

log = logging.getLogger(__name__)

TLS_TARGET = "zenoh_link_tls::unicast"
ACCEPT_TARGET = "zenoh_transport::unicast::establishment::accept"
TARGETS = f"{TLS_TARGET}=warn,{ACCEPT_TARGET}=debug"
"""The directives added to Zenoh's log filter (tracing's ``EnvFilter`` syntax)."""

ACCEPTED = "New transport link accepted"
"""How the accepting side's line for an admitted peer starts (not a refusal)."""

WARN_EVERY_S = 5.0
"""At most one warning on the log per this many seconds (a refused peer retries often)."""

_LOG_READY = False
"""Zenoh's log is set up (once per process)."""

_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_LINE = re.compile(r"^\S+\s+(?P<level>TRACE|DEBUG|INFO|WARN|ERROR)\s+(?:\S+\s+)?ThreadId\(\d+\)\s+"
                   r"(?P<target>[\w:]+):\s(?P<message>.*)$")
_SOURCE = re.compile(r"\s+at\s+\S+\.rs:\d+\.?$")
_HINT = ". Hint: increase the system open file limit."  # Zenoh's, misleading here


def refusal(line: str) -> str | None:
    """The reason if ``line`` (one line of Zenoh's log) tells of a refused connection, else
    None (module docstring)."""
    m = _LINE.match(_ANSI.sub("", line).rstrip("\r\n"))
    if m is None:
        return None
    target, level, message = m["target"], m["level"], m["message"]
    if target == TLS_TARGET and level in ("WARN", "ERROR"):
        what = "TLS handshake"
    elif target == ACCEPT_TARGET and not message.startswith(ACCEPTED):
        what = "session"
    else:
        return None
    message = _SOURCE.sub("", message.replace(_HINT, "")).rstrip(".")
    return f"{what}: {message}"


def is_counting_line(line: str) -> bool:
    """Whether ``line`` is from one of :data:`TARGETS` (which this module enabled: not passed
    on to standard output, whatever it says)."""
    m = _LINE.match(_ANSI.sub("", line))
    return m is not None and m["target"] in (TLS_TARGET, ACCEPT_TARGET)


class RefusalTap:
    """The pipe in front of standard output and its reader (module docstring).

    :meth:`open` installs it (once per process: Zenoh's log can be set up only once), before
    the first Zenoh session; :meth:`close` puts standard output back and passes on what is
    still in the pipe.
    """

    def __init__(self) -> None:
        self.refused = 0
        """Refused connection attempts so far."""
        self.last_reason: str | None = None
        self._lock = threading.Lock()
        self._saved: int | None = None
        self._thread: threading.Thread | None = None
        self._next_warn_s = -float("inf")

    def open(self) -> None:
        """Put the pipe in front of standard output (again, after :meth:`close`) and enable
        the lines; idempotent while open."""
        if self._saved is not None:
            return
        with contextlib.suppress(ValueError, OSError):
            sys.stdout.flush()
        try:
            self._saved = os.dup(1)  # first: a closed descriptor 1 would be the pipe's below
        except OSError as exc:  # no standard output at all (closed by whoever started us)
            log.warning("refused Zenoh connections are not counted: no standard output (%s)",
                        exc)
            return
        read_fd, write_fd = os.pipe()
        os.dup2(write_fd, 1)
        os.close(write_fd)
        self._thread = threading.Thread(target=self._read, args=(read_fd,), daemon=True,
                                        name="zenoh-refusals")
        self._thread.start()
        global _LOG_READY  # noqa: PLW0603
        if _LOG_READY:
            return
        _LOG_READY = True
        user = os.environ.get("RUST_LOG", "").strip()
        if user:
            os.environ["RUST_LOG"] = f"{user},{TARGETS}"
            try:
                zenoh.try_init_log_from_env()  # type: ignore[no-untyped-call]
            finally:
                os.environ["RUST_LOG"] = user
        else:
            zenoh.init_log_from_env_or(f"off,{TARGETS}")

    def close(self) -> None:
        """Standard output back where it was; the reader passes on the rest and ends."""
        if self._saved is None:
            return
        with contextlib.suppress(ValueError, OSError):
            sys.stdout.flush()
        saved, self._saved = self._saved, None
        os.dup2(saved, 1)  # the pipe's last write end goes: the reader sees its end
        if self._thread is not None:
            self._thread.join(2.0)
            if self._thread.is_alive():
                return  # it still writes to ``saved``: left open rather than reused
        os.close(saved)

    def note(self, reason: str) -> None:
        """Count one refusal (the reader calls it for each refusal line)."""
        with self._lock:
            self.refused += 1
            self.last_reason = reason
            count = self.refused
        now = time.monotonic()
        if now >= self._next_warn_s:
            self._next_warn_s = now + WARN_EVERY_S
            log.warning("zenoh refused a connection (%s); %d refused so far", reason, count)

    def _read(self, fd: int) -> None:
        out = self._saved  # the real standard output (closed only after this thread ends)
        pending = b""
        try:
            while chunk := os.read(fd, 65536):
                pending += chunk
                *lines, pending = pending.split(b"\n")
                for raw in lines:
                    self._line(raw + b"\n", out)
            if pending:
                self._line(pending, out)
        except OSError:
            pass
        finally:
            os.close(fd)

    def _line(self, raw: bytes, out: int | None) -> None:
        text = raw.decode("utf-8", "replace")
        if is_counting_line(text):
            reason = refusal(text)
            if reason is not None:
                self.note(reason)
            return
        if out is not None:
            view = memoryview(raw)
            with contextlib.suppress(OSError):
                while view:
                    view = view[os.write(out, view):]


TAP: RefusalTap | None = None
"""The process's tap, once :func:`install` has run."""


def install() -> RefusalTap:
    """The process's :class:`RefusalTap`, opened (its count kept across a close and reopen)."""
    global TAP  # noqa: PLW0603
    if TAP is None:
        TAP = RefusalTap()
    TAP.open()
    return TAP


def install_for(config: Any) -> RefusalTap | None:
    """:func:`install` where a Zenoh section (``config``) sets up TLS or user-password
    authentication, the only case with something to refuse; None otherwise."""
    return install() if config.tls is not None or config.auth is not None else None


def log_ready() -> bool:
    """Whether this module has set up Zenoh's log (it can be set up once per process)."""
    return _LOG_READY


def refused() -> int:
    """Refused connection attempts so far (0 without a tap)."""
    return TAP.refused if TAP is not None else 0
