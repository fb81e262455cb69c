"""``homing certs DIR`` and ``homing keygen FILE``: the key material of a secured vehicle.

``homing certs DIR [--names companion camera ...] [--host H ...] [--days N]`` makes, with
the ``openssl`` command (run as a subprocess; nothing to install in Python):

- ``DIR/ca.pem`` and ``DIR/ca.key``: a private certificate authority (EC P-256, self-signed,
  ``basicConstraints CA:TRUE``). Keep ``ca.key`` off the vehicle once the nodes are signed.
- ``DIR/NAME.pem`` and ``DIR/NAME.key`` for every ``--names`` entry: a certificate signed by
  that CA whose subject common name is NAME (what the access-control rules match, e.g.
  ``zenoh.access_control.bearings_from: [camera]``), with the subject alternative names
  ``--host`` (default ``localhost`` and ``127.0.0.1``; add the vehicle's address or host name:
  a TLS client checks the name it connects to against them) and both the server and the
  client extended key usage (a node may listen and connect, mutual TLS).

A CA already in DIR (``ca.pem`` and ``ca.key``) is reused, so a node added later
(``homing certs DIR --names ground``) is signed by the same authority; ``--new-ca`` replaces it
(every node must then be signed again). Private keys are written with mode 0600. A node's
existing files are never overwritten unless ``--force``.

``homing keygen FILE`` writes a MAVLink 2 signing key: 32 random bytes from the operating
system (``secrets.token_bytes``), mode 0600, the format ``mavlink.signing_key_file`` reads.
``--passphrase`` instead reads a passphrase (one line on stdin, or a prompt on a terminal)
and writes its SHA-256, the key MAVProxy's ``signing setup PASSPHRASE`` gives the autopilot.
The same key goes to the autopilot and the companion.
"""

from __future__ import annotations

import argparse
import datetime
import getpass
import hashlib
import ipaddress
import os
import secrets
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from companion.errors import ConfigError

DEFAULT_NAMES = ("companion", "camera")
"""The nodes ``homing certs`` signs by default: the companion (``homing fly``) and the camera
pipeline (``homing detect`` or the simulator's camera)."""

DEFAULT_HOSTS = ("localhost", "127.0.0.1")
"""Subject alternative names every certificate carries (loopback tests and the simulator)."""

SIGNING_KEY_BYTES = 32
"""MAVLink 2 signing keys are 32 bytes (SHA-256 secret)."""


def _openssl() -> str:
    exe = shutil.which("openssl")
    if exe is None:
        raise ConfigError("openssl: not found on PATH; install it (apt install openssl) and retry")
    return exe


def _run(exe: str, args: Sequence[str]) -> None:
    proc = subprocess.run([exe, *args], capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["no message"])[-1]
        raise ConfigError(f"openssl {args[0]}: failed (exit {proc.returncode}): {last}")


def _san(hosts: Sequence[str]) -> str:
    """``subjectAltName`` value for ``hosts``: IP:... for addresses, DNS:... for names."""
    parts = []
    for host in hosts:
        try:
            parts.append(f"IP:{ipaddress.ip_address(host)}")
        except ValueError:
            parts.append(f"DNS:{host}")
    return ",".join(parts)


def _check_name(name: str, what: str) -> None:
    if not name or not all(c.isalnum() or c in "-_." for c in name) or name.startswith("."):
        raise ConfigError(f"{what}: {name!r}: use letters, digits, '-', '_' or '.'")


def _key(exe: str, path: Path) -> None:
    old = os.umask(0o077)  # the key is never readable by others, not even for a moment
    try:
        _run(exe, ["genpkey", "-algorithm", "EC", "-pkeyopt", "ec_paramgen_curve:P-256",
                   "-out", str(path)])
    finally:
        os.umask(old)
    path.chmod(0o600)


EXPIRY_WARN_DAYS = 30
"""``homing check``, ``homing fly`` and ``homing detect`` warn this many days before a
certificate in the ``zenoh.tls`` section expires (after it, every peer refuses the node)."""


def not_after(path: Path) -> datetime.datetime | None:
    """When the PEM certificate ``path`` expires (UTC), by ``openssl x509 -enddate``; None
    when openssl is missing or cannot read it (the session's own check then says why)."""
    exe = shutil.which("openssl")
    if exe is None:
        return None
    proc = subprocess.run([exe, "x509", "-enddate", "-noout", "-in", str(path)],
                          capture_output=True, text=True, check=False)
    text = proc.stdout.strip()
    if proc.returncode != 0 or not text.startswith("notAfter="):
        return None
    try:
        when = datetime.datetime.strptime(text.removeprefix("notAfter="), "%b %d %H:%M:%S %Y %Z")
    except ValueError:
        return None
    return when.replace(tzinfo=datetime.UTC)


def expiry_warnings(tls: Any, now: datetime.datetime | None = None) -> list[str]:
    """A sentence for each certificate of a ``zenoh.tls`` section (the CA's and the node's)
    that has expired or expires within :data:`EXPIRY_WARN_DAYS` days."""
    if tls is None:
        return []
    now = now or datetime.datetime.now(datetime.UTC)
    out = []
    for key, path in (("zenoh.tls.ca", tls.ca), ("zenoh.tls.cert", tls.cert)):
        when = not_after(Path(path)) if path else None
        if when is None:
            continue
        day = when.strftime("%Y-%m-%d")
        if when <= now:
            out.append(f"{key}: {path} expired on {day}: every peer refuses this node; make new "
                       "certificates (homing certs DIR --force, docs/security.md)")
        elif when - now <= datetime.timedelta(days=EXPIRY_WARN_DAYS):
            days = (when - now).days
            out.append(f"{key}: {path} expires in {days} day{'s' if days != 1 else ''} ({day}): "
                       "then every peer refuses this node; make new certificates (homing certs "
                       "DIR --force, docs/security.md)")
    return out


def make_certs(directory: Path, names: Sequence[str] = DEFAULT_NAMES,
               hosts: Sequence[str] = DEFAULT_HOSTS, days: int = 825,
               force: bool = False, new_ca: bool = False) -> list[Path]:
    """One signed certificate per name in ``directory``, by the CA there (made first if
    there is none, or if ``new_ca``) (module docstring).

    Returns the files written. Raises :class:`ConfigError` (one line) when openssl is
    missing or fails, a name is not a plain word, half a CA is there, or a node's file
    exists and ``force`` is off.
    """
    if days < 1:
        raise ConfigError(f"--days: {days}: must be at least 1")
    if not names:
        raise ConfigError("--names: give at least one node name")
    for name in names:
        _check_name(name, "--names")
        if name == "ca":
            raise ConfigError("--names: 'ca' is the authority's own file name; pick another")
    for host in hosts:
        _check_name(host.replace(":", ""), "--host")
    exe = _openssl()
    directory.mkdir(parents=True, exist_ok=True)
    ca_pem, ca_key = directory / "ca.pem", directory / "ca.key"
    make_ca = new_ca or not (ca_pem.exists() or ca_key.exists())
    if not make_ca and not (ca_pem.exists() and ca_key.exists()):
        half = ca_key if ca_pem.exists() else ca_pem
        raise ConfigError(f"{half}: missing beside its pair; restore it or pass --new-ca")
    nodes = [directory / f"{n}{ext}" for n in names for ext in (".pem", ".key")]
    if not force:
        taken = [str(p) for p in nodes if p.exists()]
        if taken:
            raise ConfigError(f"{taken[0]}: exists; pass --force to replace the certificates")
    if make_ca:
        _key(exe, ca_key)
        _run(exe, ["req", "-x509", "-new", "-key", str(ca_key), "-sha256", "-days", str(days),
                   "-subj", "/CN=homing CA", "-out", str(ca_pem),
                   "-addext", "basicConstraints=critical,CA:TRUE",
                   "-addext", "keyUsage=critical,keyCertSign,cRLSign"])
    ext = ("basicConstraints=critical,CA:FALSE\n"
           "keyUsage=critical,digitalSignature,keyEncipherment\n"
           "extendedKeyUsage=serverAuth,clientAuth\n"
           f"subjectAltName={_san(hosts)}\n")
    with tempfile.TemporaryDirectory() as tmp:
        ext_file = Path(tmp) / "node.ext"
        ext_file.write_text(ext)
        for name in names:
            key, pem, csr = directory / f"{name}.key", directory / f"{name}.pem", Path(tmp) / "n.csr"
            _key(exe, key)
            _run(exe, ["req", "-new", "-key", str(key), "-subj", f"/CN={name}", "-out", str(csr)])
            serial = f"0x{secrets.randbits(63) | 1 << 62:x}"  # unique across runs of one CA
            _run(exe, ["x509", "-req", "-in", str(csr), "-CA", str(ca_pem), "-CAkey", str(ca_key),
                       "-set_serial", serial, "-sha256", "-days", str(days),
                       "-extfile", str(ext_file), "-out", str(pem)])
    return ([ca_pem, ca_key] if make_ca else []) + nodes


def write_signing_key(path: Path, force: bool = False, passphrase: str | None = None) -> None:
    """Write a 32-byte key to ``path`` with mode 0600 (created so, never world-readable):
    random bytes, or the SHA-256 of ``passphrase`` (UTF-8) when given.

    Raises :class:`ConfigError` if the file exists and ``force`` is off, the passphrase is
    empty, or the file cannot be written.
    """
    if passphrase is not None and not passphrase:
        raise ConfigError("--passphrase: empty passphrase")
    key = (secrets.token_bytes(SIGNING_KEY_BYTES) if passphrase is None
           else hashlib.sha256(passphrase.encode()).digest())
    flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if force else os.O_EXCL)
    try:
        fd = os.open(path, flags, 0o600)
    except FileExistsError:
        raise ConfigError(f"{path}: exists; pass --force to replace the key") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot write: {exc.strerror or exc}") from None
    with os.fdopen(fd, "wb") as f:
        os.fchmod(f.fileno(), 0o600)  # --force on an existing file keeps its old mode otherwise
        f.write(key)


def cmd_certs(args: argparse.Namespace) -> int:
    """``homing certs DIR``: print the files written, exit 0."""
    hosts = list(DEFAULT_HOSTS) + [h for h in args.host if h not in DEFAULT_HOSTS]
    for path in make_certs(args.dir, args.names, hosts, args.days, args.force, args.new_ca):
        print(path)
    return 0


def cmd_keygen(args: argparse.Namespace) -> int:
    """``homing keygen FILE``: write the key, print its path, exit 0."""
    phrase = None
    if args.passphrase:
        phrase = (getpass.getpass("passphrase: ") if sys.stdin.isatty()
                  else sys.stdin.readline().rstrip("\r\n"))
    write_signing_key(args.file, args.force, phrase)
    print(args.file)
    return 0


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """The ``homing certs`` and ``homing keygen`` sub-commands."""
    p = sub.add_parser("certs", help="make a CA and per-node TLS certificates for Zenoh",
                       description="Make a private certificate authority and one certificate "
                       "per node (common name = node name) for Zenoh mutual TLS, with openssl. "
                       "See docs/security.md.")
    p.add_argument("dir", type=Path, help="output directory (created if missing)")
    p.add_argument("--names", nargs="+", default=list(DEFAULT_NAMES), metavar="NAME",
                   help="node names to sign (default: companion camera)")
    p.add_argument("--host", action="append", default=[], metavar="HOST",
                   help="extra subject alternative name (the vehicle's IP or host name); "
                        "localhost and 127.0.0.1 are always included; repeatable")
    p.add_argument("--days", type=int, default=825, help="validity in days (default 825)")
    p.add_argument("--force", action="store_true", help="replace the nodes' existing files")
    p.add_argument("--new-ca", action="store_true",
                   help="make a new CA even if DIR has one (re-sign every node)")
    p.set_defaults(func=cmd_certs)
    k = sub.add_parser("keygen", help="write a 32-byte MAVLink 2 signing key (mode 0600)",
                       description="Write a random 32-byte MAVLink 2 signing key for "
                       "mavlink.signing_key_file and the autopilot. See docs/security.md.")
    k.add_argument("file", type=Path, help="key file to create")
    k.add_argument("--passphrase", action="store_true",
                   help="the SHA-256 of a passphrase read from stdin (MAVProxy's 'signing "
                        "setup PASSPHRASE' key) instead of random bytes")
    k.add_argument("--force", action="store_true", help="replace an existing file")
    k.set_defaults(func=cmd_keygen)
