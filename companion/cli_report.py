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
    from companion.security_report import mission_security  # noqa: PLC0415

    summary, warnings = mission_security(mission)
    print(f"  {summary}")
    for text in warnings:
        print(f"  warning: {text}")
    print_values(mission)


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
