"""``homing check``'s printout of a mission (companion.cli): the field and control
settings, eps, the desired angles and the chosen pair at home, the gimbal aim, the safety
filter, and every value in force with where it came from."""

from __future__ import annotations

import math
from typing import Any


def print_mission(mission: Any) -> None:
    import numpy as np  # noqa: PLC0415

    from companion.core.field import navigation_field  # noqa: PLC0415

    f = mission.field
    print(f"  field: terminal={f.terminal} range_proxy={f.range_proxy} "
          f"guard_margin={f.guard_margin:g} guard={f.guard} tangential_gain={f.tangential_gain:g}")
    c = mission.control
    integral = (f"integral action T_i {c.integral_time_s:g} s (zone |f| < {c.integral_zone:g}, "
                f"at most {c.integral_max_accel:g} m/s^2)" if c.integral_time_s > 0
                else "no integral action")
    sched = (f" (times clamp(range / {c.schedule_range_m:g} m, {c.schedule_min_scale:g}, 1): "
             "gain_schedule range)" if c.gain_schedule == "range" else "")
    print(f"  control: accel_gain {c.accel_gain:g}{sched}, damping {c.damping:g}/s, {integral}, "
          f"{mission.mavlink.setpoint} setpoints")
    print(f"  eps bound (min u_p*.u_q* - cos fov): {mission.eps_bound:.6f}")
    how = "auto = half the bound" if f.eps == "auto" else "from the file"
    print(f"  eps in use: {mission.eps:.6f} ({how})")
    print("  desired pairwise angles [deg]:")
    for (a, b), deg in mission.desired_pair_angles_deg().items():
        print(f"    {a}-{b}: {deg:.2f}")
    u = mission.home_bearings
    fv = navigation_field(u, u, mission.eps, f.terminal, f.range_proxy, f.guard_margin)
    i, j = fv.pair
    print(f"  chosen pair at home (eq. chosenpair; every delta is 0 there, ties to the first "
          f"valid pair): {mission.landmark_ids[i]}-{mission.landmark_ids[j]}")
    print(f"  |f| at home: {float(np.linalg.norm(fv.f)):.3g}")
    g = mission.gimbal
    if g.aim == "enclosing":
        print(f"  gimbal aim: the centre of the bearings' smallest enclosing cone (at home the "
              f"widest landmark is {mission.home_enclosing_deg():.1f} deg off it, "
              f"{mission.home_cone_deg():.1f} deg off the mean bearing; docs/safety.md)")
    else:
        print(f"  gimbal aim: the mean bearing (at home the widest landmark is "
              f"{mission.home_cone_deg():.1f} deg off it)")
    sf = mission.safety
    if mission.safety_on:
        fov_deg = math.degrees(mission.fov_rad)
        room = fov_deg / 2 - sf.margin_deg if sf.constraint == "cone" else fov_deg - sf.margin_deg
        how = "auto" if sf.enabled == "auto" else "true"
        print(f"  safety filter (docs/safety.md): on (safety.enabled: {how}), constraint "
              f"{sf.constraint}, every landmark "
              f"{sf.margin_deg:g} deg inside: {room:.1f} deg "
              f"({'off the gimbal axis' if sf.constraint == 'cone' else 'pairwise'}; at home "
              f"the widest landmark is {mission.home_cone_deg():.1f} deg off the mean bearing); "
              f"it reads the tracker's bearing rates and the reported velocity; ranges "
              f"{sf.min_range_m:g}-{sf.max_range_m:g} m, from {sf.initial_range_m:g} m by "
              f"parallax; reaction {sf.reaction_time_s:g} s, braking share {sf.brake_share:g}")
    elif mission.safety_off_reason is not None:
        print(f"  safety filter: off (safety.enabled: auto, but {mission.safety_off_reason}; "
              "docs/safety.md)")
    else:
        print("  safety filter: off (safety.enabled: false; docs/safety.md)")
    for line in security_lines(mission):
        print(f"  {line}")
    print_values(mission)


def _zenoh_host(endpoint: str) -> str | None:
    """The host of a ``PROTOCOL/HOST:PORT[?...]`` Zenoh endpoint (None for another kind)."""
    proto, sep, rest = endpoint.partition("/")
    if not sep or proto not in ("tcp", "udp", "tls", "quic", "ws"):
        return None
    address = rest.split("?", 1)[0].split("#", 1)[0]
    host = address.rpartition(":")[0]
    return host.strip("[]")


def _loopback(host: str) -> bool:
    return host == "localhost" or host.startswith("127.") or host == "::1"


def zenoh_security(z: Any) -> tuple[str, list[str]]:
    """A Zenoh section's locks as a phrase (``Zenoh mutual TLS; ...``), and its warnings (each
    a sentence): open on an endpoint another computer can reach, a TLS certificate expired
    or expiring within 30 days (companion.certs.expiry_warnings)."""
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
    remote = [e for e in endpoints if (h := _zenoh_host(e)) is not None and not _loopback(h)]
    if remote:
        where = f"reachable from other computers: {', '.join(remote)}"
    else:
        where = "loopback only" if endpoints else "no endpoint"
    zenoh_locks = "; ".join(locks) if locks else "open (no TLS, no password, no access control)"
    from companion.certs import expiry_warnings  # noqa: PLC0415

    warnings = expiry_warnings(z.tls)
    if remote and z.tls is None and z.auth is None:
        warnings.append(f"Zenoh is open on {', '.join(remote)}: any node that reaches it can "
                        "publish bearings and steer the vehicle; turn on zenoh.tls or "
                        "zenoh.auth, and zenoh.access_control (docs/security.md)")
    return f"Zenoh {zenoh_locks}, {where}", warnings


def security_lines(mission: Any) -> list[str]:
    """``homing check``'s account of who can steer the vehicle (docs/security.md): the Zenoh
    locks in force, MAVLink signing, and a warning where an open link is reachable from
    another computer."""
    summary, _ = zenoh_security(mission.zenoh)
    signed = "signed" if mission.mavlink.signing_key_file else "unsigned"
    return [f"security (docs/security.md): {summary}; MAVLink {signed}",
            *(f"warning: {w}" for w in security_warnings(mission))]


def security_warnings(mission: Any) -> list[str]:
    """An open Zenoh endpoint or an unsigned MAVLink network link that another computer can
    reach, each a sentence (``homing check`` prints them; ``homing fly`` logs them at its
    start)."""
    mav = mission.mavlink
    out = zenoh_security(mission.zenoh)[1]
    scheme, _, rest = mav.url.partition(":")
    network = scheme in ("udpin", "udp", "udpout", "tcp", "tcpin")
    mav_host = rest.rpartition(":")[0] if network else None
    if mav_host is not None and not _loopback(mav_host) and not mav.signing_key_file:
        out.append(f"MAVLink is unsigned on {mav.url}: another computer there can send "
                   "the autopilot commands as the companion; set mavlink.signing_key_file "
                   "(docs/security.md section 6)")
    return out


def print_values(mission: Any) -> None:
    """Every value in force and where it came from (the file, the autopilot's defaults, the
    general default)."""
    import msgspec  # noqa: PLC0415

    values = msgspec.to_builtins(mission.file)
    print(f"  values in force (from: the file, {mission.mavlink.autopilot} defaults, or the "
          f"general default):")
    for key, origin in mission.origins:
        section, _, leaf = key.partition(".")
        value = values[section] if not leaf else values[section][leaf]
        print(f"    {key}: {value}  [{origin}]")
