"""Who can steer the vehicle, from a file's settings (docs/security.md): the Zenoh locks in
force, MAVLink signing, and a warning for each link another computer can reach unlocked or a
TLS certificate near or past its end. ``homing check`` prints it (companion.cli_report,
companion.detect.command); ``homing fly`` and ``homing detect`` log the warnings at start."""

from __future__ import annotations

from typing import Any

from companion.endpoints import is_loopback, mavlink_host, zenoh_host


def zenoh_security(z: Any) -> tuple[str, list[str]]:
    """A Zenoh section's locks as a phrase (``Zenoh mutual TLS; ...``), and its warnings (each
    a sentence): open on an endpoint another computer can reach, a TLS certificate expired
    or expiring within 30 days (companion.certs.expiry_warnings)."""
    from companion.certs import expiry_warnings  # noqa: PLC0415 (openssl, only with TLS)

    locks = []
    if z.tls is not None:
        locks.append("mutual TLS" if z.tls.mutual else "TLS without client certificates "
                     "(mutual: false: any node that trusts the CA may connect)")
    if z.auth is not None:
        locks.append("user-password" + (" (dictionary_file)" if z.auth.dictionary_file else ""))
    if z.access_control is not None:
        locks.append(f"bearings only from {', '.join(z.access_control.bearings_from)}")
    elif locks:
        locks.append("no access control (any admitted node may publish bearings)")
    endpoints = [*z.connect, *z.listen]
    remote = [e for e in endpoints if (h := zenoh_host(e)) is not None and not is_loopback(h)]
    if remote:
        where = f"reachable from other computers: {', '.join(remote)}"
    else:
        where = "loopback only" if endpoints else "no endpoint"
    zenoh_locks = "; ".join(locks) if locks else "open (no TLS, no password, no access control)"
    warnings = expiry_warnings(z.tls)
    if remote and z.tls is None and z.auth is None:
        warnings.append(f"Zenoh is open on {', '.join(remote)}: any node that reaches it can "
                        "publish bearings and steer the vehicle; turn on zenoh.tls or "
                        "zenoh.auth, and zenoh.access_control (docs/security.md)")
    return f"Zenoh {zenoh_locks}, {where}", warnings


def mission_security(mission: Any) -> tuple[str, list[str]]:
    """A mission's security line (``security (docs/security.md): Zenoh ...; MAVLink signed``)
    and its warnings: :func:`zenoh_security`'s, and unsigned MAVLink on a network link another
    computer can reach."""
    mav = mission.mavlink
    summary, warnings = zenoh_security(mission.zenoh)
    signed = "signed" if mav.signing_key_file else "unsigned"
    host = mavlink_host(mav.url)
    if host is not None and not is_loopback(host) and not mav.signing_key_file:
        warnings.append(f"MAVLink is unsigned on {mav.url}: another computer there can send "
                        "the autopilot commands as the companion; set mavlink.signing_key_file "
                        "(docs/security.md section 6)")
    return f"security (docs/security.md): {summary}; MAVLink {signed}", warnings
