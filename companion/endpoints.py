"""Endpoint grammar: MAVLink URLs and Zenoh locators, checked when a file is read.

``homing check`` and every command that loads a mission or world reject a bad endpoint
with one line naming the file and the key, rather than leaving it to fail (or to wait
forever) when the link opens.

MAVLink URLs, as ``pymavlink.mavutil.mavlink_connection`` reads them and as
:mod:`companion.io.mavlink_transport` opens them::

    udpin:HOST:PORT  udp:HOST:PORT  udpout:HOST:PORT  tcp:HOST:PORT  tcpin:HOST:PORT
    /dev/DEVICE[,BAUD]  COMn[,BAUD]

Zenoh locators: ``PROTOCOL/ADDRESS[?METADATA][#CONFIG]``; for ``tcp``, ``udp``, ``tls``,
``quic`` and ``ws`` the address is ``HOST:PORT`` (IPv6 hosts in brackets), for
``unixsock-stream`` a socket path, for ``serial`` a device. A port is 1-65535 (a Zenoh
``listen`` endpoint may say 0: any free port).
"""

from __future__ import annotations

import re

from companion.filedecode import fail

MAVLINK_SCHEMES = ("udpin", "udp", "udpout", "tcp", "tcpin")
ZENOH_HOST_PORT = ("tcp", "udp", "tls", "quic", "ws")
ZENOH_OTHER = ("unixsock-stream", "unixpipe", "serial", "vsock")

_LABEL = re.compile(r"^(?!-)[A-Za-z0-9-]{1,63}(?<!-)$")
_IPV4ISH = re.compile(r"^[0-9.]+$")
_IPV6 = re.compile(r"^\[[0-9A-Fa-f:.%a-z0-9]+\]$")
_COM = re.compile(r"^COM[1-9][0-9]*$", re.IGNORECASE)
MAX_BAUD = 20_000_000
"""Above any UART a flight controller has (the check is for typos, not for the hardware)."""


def host_problem(host: str) -> str | None:
    """Why ``host`` is not an IPv4 address, a host name or a bracketed IPv6 address."""
    if not host:
        return "no host"
    if _IPV4ISH.match(host):
        parts = host.split(".")
        if len(parts) != 4 or not all(p.isdigit() and int(p) <= 255 for p in parts):
            return f"{host!r} is not an IPv4 address (four numbers 0-255)"
        return None
    if host.startswith("["):
        return None if _IPV6.match(host) else f"{host!r} is not a bracketed IPv6 address"
    if len(host) > 253 or not all(_LABEL.match(label) for label in host.rstrip(".").split(".")):
        return f"{host!r} is not a valid host name"
    return None


def host_port_problem(text: str, allow_zero: bool = False) -> str | None:
    """Why ``text`` is not ``HOST:PORT`` with PORT 1-65535 (0-65535 with ``allow_zero``)."""
    host, sep, port = text.rpartition(":")
    if not sep:
        return f"expected HOST:PORT, got {text!r}"
    if not port.isdigit():
        return f"port {port!r} is not a number" if port else "no port after the ':'"
    low = 0 if allow_zero else 1
    if not low <= int(port) <= 65535:
        return f"port {int(port)} is out of range ({low}-65535)"
    return host_problem(host)


def mavlink_url_problem(url: str) -> str | None:
    """Why ``url`` is not a MAVLink URL this project opens (None if it is)."""
    if not url:
        return "empty URL"
    if url.startswith("/dev/") or _COM.match(url.partition(",")[0]):
        device, sep, baud = url.partition(",")
        if device in ("/dev/", "") or device.endswith("/"):
            return f"{url!r}: no device name"
        if sep and not (baud.isdigit() and 0 < int(baud) <= MAX_BAUD):
            return f"{url!r}: baud rate {baud!r} is not a positive number (e.g. /dev/ttyACM0,115200)"
        return None
    scheme, sep, rest = url.partition(":")
    if not sep or scheme not in MAVLINK_SCHEMES:
        return (f"{url!r}: unknown scheme (udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
                "tcpin:HOST:PORT, or a serial device /dev/ttyX[,BAUD])")
    problem = host_port_problem(rest)
    return None if problem is None else f"{url!r}: {problem}"


def zenoh_locator_problem(locator: str, listen: bool = False) -> str | None:
    """Why ``locator`` is not a Zenoh endpoint (None if it is); ``listen`` allows port 0."""
    proto, sep, address = locator.partition("/")
    if not sep or not proto:
        return f"{locator!r}: expected PROTOCOL/ADDRESS, e.g. tcp/127.0.0.1:7447"
    address = re.split(r"[?#]", address, maxsplit=1)[0]
    if proto in ZENOH_HOST_PORT:
        problem = host_port_problem(address, allow_zero=listen)
        return None if problem is None else f"{locator!r}: {problem}"
    if proto in ZENOH_OTHER:
        return None if address else f"{locator!r}: no address after {proto}/"
    return (f"{locator!r}: unknown protocol {proto!r} (known: "
            f"{', '.join(ZENOH_HOST_PORT + ZENOH_OTHER)})")


def is_loopback(host: str) -> bool:
    """``localhost``, an address of 127.0.0.0/8, or ::1 (the loopback rule, docs/interfaces.md)."""
    return host == "localhost" or host.startswith("127.") or host in ("::1", "[::1]")


def zenoh_host(locator: str) -> str | None:
    """The host of a ``PROTOCOL/HOST:PORT[?...]`` Zenoh locator (None for another kind)."""
    proto, sep, address = locator.partition("/")
    if not sep or proto not in ZENOH_HOST_PORT:
        return None
    return re.split(r"[?#]", address, maxsplit=1)[0].rpartition(":")[0].strip("[]")


def mavlink_host(url: str) -> str | None:
    """The host of a network MAVLink URL (``udpin:HOST:PORT``, ...; None for a serial port)."""
    scheme, sep, rest = url.partition(":")
    return rest.rpartition(":")[0] if sep and scheme in MAVLINK_SCHEMES else None


def check_mavlink(source: str, key: str, url: str) -> None:
    """Raise the one-line ConfigError ``source: key: reason`` for a bad MAVLink URL."""
    problem = mavlink_url_problem(url)
    if problem is not None:
        fail(source, key, problem)


def check_zenoh(source: str, key: str, locators: list[str], listen: bool) -> None:
    """Raise the one-line ConfigError ``source: key[n]: reason`` for a bad Zenoh locator."""
    for n, locator in enumerate(locators):
        problem = zenoh_locator_problem(locator, listen=listen)
        if problem is not None:
            fail(source, f"{key}[{n}]", problem)


_RUST_AT = re.compile(r"\s+at\s+\S+\.rs:\d+\.?")
_JSON5_MSG = re.compile(r'msg: "(?P<msg>.*?)", location', re.DOTALL)


def zenoh_error_text(exc: BaseException) -> str:
    """A Zenoh error as one line for people: no Rust source paths (``at /root/.cargo/...
    .rs:61``), no ``Json5Err(Message { ... })`` wrapper, no line breaks."""
    text = _RUST_AT.sub("", str(exc))
    inner = _JSON5_MSG.search(text) if "Json5Err" in text else None
    if inner is not None:
        text = inner.group("msg")
    return " ".join(text.split()).rstrip(".")
