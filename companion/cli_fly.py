"""``homing fly MISSION``: its flags and its command (companion.cli registers it)."""

from __future__ import annotations

import argparse
from pathlib import Path

from companion.cli_common import add_set_flag, config_path, read_kind


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("fly", help="the companion process: Zenoh bearings in, MAVLink setpoints out",
                       description="Run the companion as on the drone: subscribe to the bearings, "
                       "fly the field with acceleration setpoints while the pilot has the vehicle "
                       "in GUIDED (OFFBOARD), until arrival, abort or a signal. While waiting it "
                       "says on stderr what for (heartbeat, bearings, the pilot's mode); in "
                       "flight a status line every 2 s; it warns (stderr, STATUSTEXT, status, "
                       "log) about landmark ids the camera reports that the mission lacks and "
                       "mission ids it stops seeing. Exit status: 0 done, 1 abort, 2 bad "
                       "input, 130 after Ctrl-C (SIGINT) and 143 after SIGTERM, both once the "
                       "braking stop has been sent.")
    p.add_argument("mission", type=Path, help="mission YAML file")
    p.add_argument("--log", type=Path, metavar="FILE", action="append",
                   help="write every control tick and event: FILE.mcap (MCAP, for Foxglove and "
                   "the mcap tools) or FILE.jsonl (JSON lines); may be given twice")
    p.add_argument("--tlog", type=Path, metavar="FILE.tlog",
                   help="record every MAVLink frame sent and received on the autopilot link "
                   "(MAVProxy's telemetry-log format)")
    from companion.logs.live import add_flag  # noqa: PLC0415

    add_flag(p, "the flight")
    p.add_argument("--mavlink", metavar="URL", default=None,
                   help="the autopilot's endpoint instead of mavlink.url (udpin:HOST:PORT, "
                   "udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT, /dev/ttyX,BAUD)")
    p.add_argument("--connect", metavar="LOCATOR", action="append", default=None,
                   help="Zenoh endpoint to connect to instead of zenoh.connect (repeatable; "
                   "e.g. tcp/192.168.1.10:7447)")
    p.add_argument("--listen", metavar="LOCATOR", action="append", default=None,
                   help="Zenoh endpoint to listen on instead of zenoh.listen (repeatable)")
    add_set_flag(p, "mission")
    p.add_argument("--quiet", action="store_true",
                   help="only warnings on stderr (no waiting messages, no status line)")
    p.add_argument("--repeat", action="store_true",
                   help="keep running after the hand-over: once the autopilot has left "
                   "GUIDED (OFFBOARD) and the pilot selects it again, home again (any number "
                   "of times, until a signal or an abort)")
    p.set_defaults(func=cmd_fly)


def cmd_fly(args: argparse.Namespace) -> int:
    """``homing fly MISSION``: the companion loop."""
    import logging  # noqa: PLC0415

    from companion.app import fly  # noqa: PLC0415
    from companion.config import build_mission  # noqa: PLC0415
    from companion.overrides import Override, parse_set, validated  # noqa: PLC0415

    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO,
                        format="homing fly: %(message)s")
    from companion.logs.sink import log_format  # noqa: PLC0415

    for log_path in args.log or []:
        log_format(log_path)  # a bad suffix is bad input (exit 2) before anything flies
    path = config_path(args.mission)
    raw = read_kind(path, "fly", "mission")
    sets = [parse_set(text) for text in args.sets]
    if args.mavlink is not None:
        sets.append(Override("mavlink.url", args.mavlink, f"--mavlink {args.mavlink}"))
    for flag, key, values in (("--connect", "zenoh.connect", args.connect),
                              ("--listen", "zenoh.listen", args.listen)):
        if values is not None:
            sets.append(Override(key, list(values), " ".join(f"{flag} {v}" for v in values)))
    mission = validated(lambda r: build_mission(r, str(path)), raw, str(path), sets)
    from companion.autopilot_defaults import mission_override_warning  # noqa: PLC0415

    warning = mission_override_warning(mission)
    if warning is not None:
        logging.getLogger("companion.cli").warning("%s", warning)
    return fly(mission, args.log, tlog_path=args.tlog, foxglove=args.foxglove,
               repeat=args.repeat)
