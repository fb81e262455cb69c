"""The SITLs: what each is, where it listens, how it is started, stopped and reniced.

``--launch`` starts the autopilot's own simulator with its launcher (``--ardupilot-launcher``,
``--px4-launcher``; docs/sitl.md section 1) in a fresh run directory and kills it at the end,
also on Ctrl-C, SIGTERM and errors. A launcher takes the run directory as its only argument,
starts the simulator detached and writes its pid file (:data:`FLAVOURS` ``pidfile``, plus
``wrapper.pid`` for ArduCopter's waiting shell). Before launching, the pilot's and the
companion's ports must be free: another SITL or client would take the connection an
ArduCopter SITL waits for, or the PX4 instance's ports.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import socket
import subprocess
import time
from pathlib import Path

from bench.sitl.errors import SetupError

log = logging.getLogger("sitl_flight")

SITL_DIR = Path(os.environ.get("SITL") or Path.home() / "sitl")
"""Where the SITL builds, their launchers and the run directories are (docs/sitl.md section 1):
the ``SITL`` environment variable, default ``~/sitl``."""

FLAVOURS = {
    "ardupilot": {"gcs": "tcp:127.0.0.1:5760", "companion": "tcp:127.0.0.1:5762",
                  "launcher": SITL_DIR / "run_arducopter.sh", "pidfile": "arducopter.pid",
                  "name": "ArduCopter SITL"},
    "px4": {"gcs": "udpin:127.0.0.1:14550", "companion": "udpin:127.0.0.1:14540",
            "truth": "udpin:127.0.0.1:19410", "launcher": SITL_DIR / "run_px4.sh",
            "pidfile": "px4.pid", "name": "PX4 SITL (SIH)"},
}
"""Per autopilot: the default links (docs/sitl.md, ports), the launcher and its pid file."""

PIDFILE_WAIT_S = 10.0
"""How long a launcher that exited 0 has to write the simulator's pid file (s)."""


def tcp_listening(port: int) -> bool:
    """Whether a TCP socket listens on ``port`` (read from /proc/net/tcp*, no connection made:
    connecting would take the first connection an ArduCopter SITL waits for)."""
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        with contextlib.suppress(OSError):
            for line in Path(name).read_text().splitlines()[1:]:
                cols = line.split()
                if len(cols) > 3 and cols[3] == "0A" and int(cols[1].rsplit(":", 1)[1], 16) == port:
                    return True
    return False


def udp_bindable(port: int) -> bool:
    """Whether a UDP socket can bind ``127.0.0.1:port`` (nobody holds it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def url_port(url: str) -> int:
    """The port of a pymavlink URL (``tcp:127.0.0.1:5760`` -> 5760)."""
    return int(url.rsplit(":", 1)[1])


class Sitl:
    """A SITL started with its launcher in a fresh run directory; :meth:`stop` kills it by pid."""

    def __init__(self, flavour: str, launcher: Path, run_dir: Path, urls: list[str]) -> None:
        self.flavour = flavour
        self.run_dir = run_dir
        self.pids: list[int] = []
        if not launcher.is_file():
            raise SetupError(f"launcher {launcher} not found (build the SITL first: docs/sitl.md)")
        for url in urls:
            port = url_port(url)
            busy = tcp_listening(port) if url.startswith("tcp:") else not udp_bindable(port)
            if busy:
                raise SetupError(f"{url} is already in use: another SITL or client runs; stop it, "
                                 f"or use --connect to fly the running one")
        log.info("starting %s: %s %s", FLAVOURS[flavour]["name"], launcher, run_dir)
        try:
            out = subprocess.run([str(launcher), str(run_dir)], capture_output=True, text=True,
                                 timeout=30, check=False)
        except subprocess.TimeoutExpired as exc:
            raise SetupError(f"{launcher} did not return within 30 s") from exc
        # The launcher may return before its detached shell has written the pid files (ArduCopter's
        # does): wait for the simulator's, or a SITL started here would be left running unseen.
        pidfile = run_dir / str(FLAVOURS[flavour]["pidfile"])
        deadline = time.monotonic() + PIDFILE_WAIT_S
        while out.returncode == 0 and _read_pid(pidfile) is None and time.monotonic() < deadline:
            time.sleep(0.05)
        for path in (pidfile, run_dir / "wrapper.pid"):
            pid = _read_pid(path)
            if pid is not None:
                self.pids.append(pid)
        if out.returncode != 0 or not self.pids:
            self.stop()
            raise SetupError(f"{launcher} failed (exit {out.returncode}): "
                             f"{(out.stderr or out.stdout).strip()[-400:]}")
        log.info("%s", out.stdout.strip().splitlines()[0] if out.stdout.strip() else "started")

    def alive(self) -> bool:
        return bool(self.pids) and _pid_alive(self.pids[0])

    def stop(self) -> None:
        """SIGTERM to the simulator (and the launcher's waiting shell), SIGKILL after 5 s."""
        for pid in self.pids:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(pid, signal.SIGTERM)
        deadline = time.monotonic() + 5.0
        while any(_pid_alive(p) for p in self.pids) and time.monotonic() < deadline:
            time.sleep(0.1)
        for pid in self.pids:
            if _pid_alive(pid):
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.kill(pid, signal.SIGKILL)
        if self.pids:
            log.info("stopped the SITL (pids %s)", ", ".join(map(str, self.pids)))
        self.pids = []


def _read_pid(path: Path) -> int | None:
    """The pid in ``path``, or None while it is missing or not yet a whole number."""
    try:
        return int(path.read_text().strip())
    except (OSError, ValueError):
        return None


def unique_dir(base: Path) -> Path:
    """``base``, or ``base-2``, ``base-3``, ... if it exists (two runs started within a second)."""
    path, n = base, 1
    while path.exists():
        n += 1
        path = base.with_name(f"{base.name}-{n}")
    return path


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # A zombie (exited, not reaped: the launcher's detached shell) counts as gone.
    with contextlib.suppress(OSError):
        stat = Path(f"/proc/{pid}/stat").read_text()
        return stat.rsplit(")", 1)[1].split()[0] != "Z"
    return True


def renice(pid: int, niceness: int) -> None:
    """Set the nice value of every thread of ``pid`` (Linux: a nice value is per thread)."""
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError, ValueError):
            os.setpriority(os.PRIO_PROCESS, int(task.name), niceness)
