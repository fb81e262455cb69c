"""The Foxglove WebSocket client nobody here wrote: @foxglove/ws-protocol from the npm registry,
installed with ``npm ci`` from tests/integration/js/ws-client/package-lock.json (exact versions
and integrity hashes) into a cache folder outside the repository, reused while the lock is
the same. Tests skip with the reason where Node.js or npm is missing or the install fails."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import subprocess
import time
from pathlib import Path
from typing import Any

import pytest

CLIENT = Path(__file__).parent / "js" / "ws-client"


MCAP_READER = Path(__file__).parent / "js" / "mcap-reader"


def cache_dir(package: Path = CLIENT) -> Path:
    """Where ``package`` (a folder with package.json and package-lock.json) is installed: one
    folder per lock, outside the repository."""
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    lock = (package / "package-lock.json").read_bytes()
    return base / "homing" / f"{package.name}-{hashlib.sha256(lock).hexdigest()[:16]}"


def installed(package: Path, script: str) -> Path:
    """The folder with ``script`` (copied from ``package``) and its node_modules, installed
    with ``npm ci`` from the package's lock (exact versions, integrity hashes) once per lock."""
    node, npm = shutil.which("node"), shutil.which("npm")
    if node is None or npm is None:
        pytest.skip("Node.js or npm is not installed")
    d = cache_dir(package)
    done_marker = d / ".installed"
    if not done_marker.exists():
        d.mkdir(parents=True, exist_ok=True)
        for name in ("package.json", "package-lock.json"):
            shutil.copy(package / name, d / name)
        done = subprocess.run([npm, "ci", "--no-audit", "--no-fund", "--ignore-scripts"], cwd=d,
                              capture_output=True, text=True, timeout=150, check=False)
        if done.returncode != 0:
            pytest.skip(f"npm ci failed: {done.stderr.strip().splitlines()[-1:]}")
        done_marker.touch()
    shutil.copy(package / script, d / script)
    return d


def installed_client() -> Path:
    """The folder with subscribe.js and @foxglove/ws-protocol's node_modules."""
    return installed(CLIENT, "subscribe.js")


def wait_listening(port: int, timeout_s: float, alive: Any = None) -> bool:
    """True once 127.0.0.1:``port`` accepts a TCP connection (False after ``timeout_s``, or
    as soon as ``alive()`` says the serving process is gone)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if alive is not None and not alive():
            return False
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.settimeout(0.5)
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return True
        time.sleep(0.1)
    return False


def start_subscriber(client: Path, port: int, seconds: float,
                     min_per_channel: int) -> subprocess.Popen[str]:
    """``node subscribe.js`` on ws://127.0.0.1:PORT: subscribes to every advertised channel."""
    return subprocess.Popen([shutil.which("node") or "node", str(client / "subscribe.js"),
                             f"ws://127.0.0.1:{port}", str(seconds), str(min_per_channel)],
                            cwd=client, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def result(proc: subprocess.Popen[str], timeout_s: float) -> dict[str, Any]:
    """The subscriber's JSON report (the process is killed if it overstays)."""
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    assert proc.returncode == 0, err
    report: dict[str, Any] = json.loads(out)
    return report
