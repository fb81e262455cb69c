"""``homing``: the one console script and its sub-commands (docs/interfaces.md, "The command").

A bad file or flag gets one line on stderr naming the key and the reason,
and exit status 2 (argparse does the same for flags).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from companion.errors import ConfigError

EXIT_BAD_INPUT = 2


def _add_check(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("check", help="validate a mission, world, bench or camera file",
                       description="Validate a mission, world, bench or camera file (its kind is "
                       "read from its keys): every key, range and endpoint (MAVLink URL, Zenoh "
                       "locators). For a mission or world, print the eps bound, the chosen eps, "
                       "the desired pairwise angles and the chosen pair; for a bench, its worlds "
                       "and episodes. A camera file needs OpenCV (homing[detect]). The landmark "
                       "ids a camera will report cannot be known here: `homing fly` warns about "
                       "ids it does not expect, or misses, in flight.")
    p.add_argument("file", type=Path, help="YAML file (a shipped one by its name, e.g. "
                   "configs/missions/default.yaml, works from any folder)")
    p.set_defaults(func=cmd_check)


def _add_simulate(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("simulate", help="one lockstep episode in one process, no sockets",
                       description="Fly one episode of WORLD in lockstep (simulated time, as "
                       "fast as the CPU allows) and print the metrics.")
    p.add_argument("world", type=Path, help="world YAML file")
    p.add_argument("--json", type=Path, metavar="OUT", help="write the metrics as JSON ('-': stdout)")
    p.add_argument("--plot", type=Path, metavar="PNG", help="write the episode plot")
    p.add_argument("--seed", type=int, default=None, help="noise seed (default: the world's)")
    p.add_argument("--controller", default="mission",
                   choices=["mission", "paper", "robust", "paper+mean", "paper+linear"],
                   help="field setting: the mission's (default), the paper exactly, the robust "
                   "defaults, or one option changed from the paper")
    p.add_argument("--filter", default="tracker", choices=["tracker", "hold"],
                   help="bearing filter: the companion's tracker, or hold-last (ablation)")
    add_set_flag(p, "world")
    p.set_defaults(func=cmd_simulate)


def _add_fly(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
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


def add_set_flag(p: argparse.ArgumentParser, kind: str) -> None:
    """``--set KEY=VALUE`` (repeatable) on a command that reads a ``kind`` file."""
    p.add_argument("--set", dest="sets", metavar="KEY=VALUE", action="append", default=[],
                   help=f"set one {kind} key, a dotted path, to a YAML value (repeatable; "
                   "e.g. control.accel_gain=4); checked as the file's own values")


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
    path = _config_path(args.mission)
    raw = _read_kind(path, "fly", "mission")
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


def _config_path(path: Path) -> Path:
    """``path``, or the shipped file it names (companion.resources.resolve_config)."""
    from companion.resources import resolve_config  # noqa: PLC0415

    return resolve_config(path)


def _read_kind(path: Path, command: str, kind: Any) -> dict[str, Any]:
    from companion.filekind import read_expecting  # noqa: PLC0415

    return read_expecting(path, command, kind)


def _add_sim(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("sim", help="mock autopilot and camera simulator on real endpoints",
                       description="The mock autopilot (ArduCopter-like, or PX4-like) and the Zenoh "
                       "camera simulator for WORLD, real time or --speedup N; see "
                       "`homing sim WORLD --help`.", add_help=False)
    p.add_argument("rest", nargs=argparse.REMAINDER)
    p.set_defaults(func=cmd_sim)


def cmd_sim(args: argparse.Namespace) -> int:
    """``homing sim WORLD ...``: hand over to the simulator node's own parser."""
    from sim.autopilot.node import main as sim_main  # noqa: PLC0415

    return sim_main(list(args.rest))


def _add_demo(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("demo", help="sim + companion as separate processes over real sockets",
                       description="Start `homing sim` and `homing fly` on free loopback ports, "
                       "watch the flight with a live progress line, stop both at arrival, at "
                       "max_time_s or on Ctrl-C, then print the metrics and write the plot and "
                       "the flight log. Exit 0 only if the vehicle arrived.")
    p.add_argument("world", type=Path, nargs="?", default=None,
                   help="world YAML file (default: the shipped worlds/default.yaml)")
    p.add_argument("--out", type=Path, default=Path("out/demo"), metavar="DIR",
                   help="folder for the generated world and mission, logs and plot (out/demo)")
    p.add_argument("--plot", type=Path, default=None, metavar="PNG",
                   help="episode plot (default DIR/demo.png)")
    p.add_argument("--log", type=Path, default=None, metavar="FILE", action="append",
                   help="the companion's flight log, FILE.mcap or FILE.jsonl; may be given twice "
                   "(default DIR/flight.jsonl and DIR/flight.mcap)")
    p.add_argument("--json", type=Path, default=None, metavar="METRICS",
                   help="write the metrics as JSON")
    p.add_argument("--camera", choices=["bearing", "render"], default="bearing",
                   help="bearing: the bearing-level camera simulator (default); render: rendered "
                        "images through `homing detect` (docs/detect.md)")
    from companion.logs.live import add_flag  # noqa: PLC0415

    add_flag(p, "the companion's flight", "127.0.0.1:PORT and the simulator's truth on PORT+1")
    add_set_flag(p, "world")
    p.set_defaults(func=cmd_demo)


def cmd_demo(args: argparse.Namespace) -> int:
    """``homing demo [WORLD]``: the networked demo."""
    from companion.extras import require  # noqa: PLC0415
    from companion.overrides import nested, parse_set, validated  # noqa: PLC0415
    from companion.resources import shipped  # noqa: PLC0415
    from sim.demo import run_demo  # noqa: PLC0415
    from sim.lockstep.world import build_world  # noqa: PLC0415

    require("matplotlib")
    if args.camera == "render":
        require("cv2", "--camera render")
    if args.foxglove is not None:
        from sim.demo import live_endpoints  # noqa: PLC0415

        require("foxglove", "--foxglove")
        flight, truth = live_endpoints(args.foxglove) or ("", "")  # bad input: exit 2 now
        print(f"homing demo: live in Foxglove: ws://{flight} (the flight), ws://{truth} "
              "(the truth)", file=sys.stderr)
    world = _config_path(args.world) if args.world else shipped("worlds", "default.yaml")
    raw = _read_kind(world, "demo", "world")
    sets = [parse_set(text) for text in args.sets]
    validated(lambda r: build_world(r, str(world), world.resolve().parent), raw, str(world), sets)
    plot = args.plot or args.out / "demo.png"
    log = args.log or [args.out / "flight.jsonl", args.out / "flight.mcap"]
    from companion.logs.sink import log_format  # noqa: PLC0415

    for path in log:
        log_format(path)
    print(f"homing demo: {world}: mock autopilot + camera (homing sim) and companion "
          f"(homing fly) as separate processes over loopback UDP and Zenoh", file=sys.stderr)
    m = run_demo(world, args.out, plot=plot, log=log, json_out=args.json, camera=args.camera,
                 world_overrides=nested(sets) or None, foxglove=args.foxglove)
    _print_summary(str(world), m)
    print(f"plot: {plot}\nflight log: {', '.join(map(str, log))}\ntruth: {args.out / 'truth.mcap'}\n"
          f"files: {args.out}")
    if m["companion_failure"]:
        # Even if the vehicle arrived: a companion that crashed did not finish the job
        # (hand-over, stop) and a user must see it.
        print(f"homing demo: the companion failed ({m['companion_failure']}); see "
              f"{args.out / 'fly.stderr.txt'}", file=sys.stderr)
        return 1
    return 0 if m["arrived"] else 1


def cmd_check(args: argparse.Namespace) -> int:
    """``homing check FILE``: validate and print derived values."""
    from companion.filedecode import read_yaml  # noqa: PLC0415
    from companion.filekind import expect_kind  # noqa: PLC0415

    args.file = _config_path(args.file)
    raw = read_yaml(args.file)
    kind = expect_kind(raw, args.file, "check", ("mission", "world", "bench", "camera"))
    if kind == "bench":
        from sim.bench.check import check_bench  # noqa: PLC0415

        return check_bench(args.file)
    if kind == "camera":
        from companion.detect.command import check_camera  # noqa: PLC0415

        return check_camera(args.file)
    if "start" in raw:
        from sim.lockstep.world import cone_offset, load_world  # noqa: PLC0415

        world = load_world(args.file)
        mission = world.mission
        print(f"{args.file}: world OK ({world.dim}-D, {len(world.landmark_ids)} landmarks, "
              f"mission {world.mission_path})")
        for key, where in (("home", world.home_m), ("start", world.start_m)):
            worst, lid = cone_offset(where, world.landmarks_m, world.landmark_ids)
            print(f"  camera cone at {key}: widest landmark {lid} {math.degrees(worst):.1f} deg "
                  f"off the mean bearing (half FOV {world.camera.fov_deg / 2:g} deg)")
        print(f"  start is {float(((world.start_m - world.home_m) ** 2).sum()) ** 0.5:.2f} m "
              "from home")
        from sim.lockstep.arrival_region import arrival_region  # noqa: PLC0415

        region = arrival_region(world)
        radius = world.file.arrival_radius_m
        print(f"  arrival test (noise-free, at rest): passes everywhere within "
              f"{region.inner_m:.3f} m of home and nowhere beyond {region.outer_m:.3f} m "
              f"(arrival_radius_m {radius:g})")
        if region.outer_m > radius:
            print(f"  warning: the arrival test can pass {region.outer_m:.3f} m from home, outside "
                  f"arrival_radius_m {radius:g}: lower arrival.max_angle_deg / max_delta "
                  "(docs/results.md, Arrival thresholds)")
    else:
        from companion.config import load_mission  # noqa: PLC0415

        mission = load_mission(args.file)
        print(f"{args.file}: mission OK ({len(mission.landmark_ids)} landmarks, "
              f"{mission.home_bearings.shape[1]}-D)")
    from companion.autopilot_defaults import mission_override_warning  # noqa: PLC0415

    warning = mission_override_warning(mission)
    if warning is not None:
        print(f"  {warning}")
    _print_mission(mission)
    if "start" in raw and world.vehicle.model == "unicycle" and mission.safety_on:
        print("  (the safety filter is not flown on this world: its unicycle vehicle is driven "
              "from the field by eq. (unicycle), not by an acceleration)")
    return 0


def _print_mission(mission: Any) -> None:
    import numpy as np  # noqa: PLC0415

    from companion.core.field import navigation_field  # noqa: PLC0415

    f = mission.field
    print(f"  field: terminal={f.terminal} range_proxy={f.range_proxy} "
          f"guard_margin={f.guard_margin:g} tangential_gain={f.tangential_gain:g}")
    c = mission.control
    integral = (f"integral action T_i {c.integral_time_s:g} s (zone |f| < {c.integral_zone:g}, "
                f"at most {c.integral_max_accel:g} m/s^2)" if c.integral_time_s > 0
                else "no integral action")
    print(f"  control: accel_gain {c.accel_gain:g}, damping {c.damping:g}/s, {integral}, "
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
    _print_values(mission)


def _print_values(mission: Any) -> None:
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


def cmd_simulate(args: argparse.Namespace) -> int:
    """``homing simulate WORLD``: one lockstep episode; metrics, optional plot."""
    from sim.lockstep.engine import EpisodeSpec, run_episode  # noqa: PLC0415

    if args.plot is not None:
        from companion.extras import require  # noqa: PLC0415

        require("matplotlib", "--plot")
    from companion.overrides import parse_set, validated  # noqa: PLC0415
    from sim.lockstep.world import build_world  # noqa: PLC0415

    path = args.world = _config_path(args.world)
    raw = _read_kind(path, "simulate", "world")
    world = validated(lambda r: build_world(r, str(path), path.resolve().parent), raw,
                      str(path), [parse_set(text) for text in args.sets])
    seed = world.file.seed if args.seed is None else args.seed
    spec = EpisodeSpec(world=world, seed=seed, law=args.controller, bearing_filter=args.filter,
                       keep_trace=args.plot is not None)
    result = run_episode(spec)
    m = result.metrics
    _print_summary(str(args.world), m)
    if args.json is not None:
        _write_json(args.json, m)
    if args.plot is not None:
        from sim.lockstep.plot import plot_episode  # noqa: PLC0415

        plot_episode(world, result.trace, m, args.plot, f"{args.world.name} ({args.controller})")
        print(f"plot: {args.plot}")
    return 0 if m["arrived"] else 1


def _print_summary(name: str, m: dict[str, Any]) -> None:
    verdict = "ARRIVED" if m["arrived"] else "DID NOT ARRIVE"
    when = f" in {m['time_to_arrival_s']:.1f} s" if m["time_to_arrival_s"] is not None else ""
    print(f"{name}: {verdict}{when}; final error {m['final_error_m']} m; "
          f"FOV violations {m['fov_violations']}; min FOV margin {m['min_fov_margin_deg']} deg")
    declared = (f"declared arrival {m['error_at_declaration_m']} m from home"
                if m["declared_arrived"] else "no arrival declared")
    print(f"  {declared}; path {m['path_length_m']} m for {m['straight_line_m']} m straight; "
          f"max speed {m['max_speed_mps']} m/s; setpoints {m['setpoints_sent']}")


def _write_json(path: Path, data: dict[str, Any]) -> None:
    text = json.dumps(data, indent=2) + "\n"
    if str(path) == "-":
        sys.stdout.write(text)
    else:
        path.write_text(text, encoding="utf-8")


def _add_snapshot(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from companion.snapshot import add_parser  # noqa: PLC0415

    add_parser(sub)


def _add_detect(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from companion.detect.command import add_parser  # noqa: PLC0415

    add_parser(sub)


def _add_service(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from companion.service import add_parser  # noqa: PLC0415

    add_parser(sub)


def _add_certs(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from companion.certs import add_parser  # noqa: PLC0415

    add_parser(sub)


def _add_log(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from companion.logs.command import add_parser  # noqa: PLC0415

    add_parser(sub)


def _add_bench(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from sim.bench.command import add_parser  # noqa: PLC0415

    add_parser(sub)


SUBCOMMANDS: list[Callable[[argparse._SubParsersAction[argparse.ArgumentParser]], None]] = [
    _add_fly,
    _add_sim,
    _add_demo,
    _add_snapshot,
    _add_check,
    _add_simulate,
    _add_bench,
    _add_detect,
    _add_service,
    _add_certs,
    _add_log,
]


ON_THE_DRONE = ("fly", "snapshot", "log")
"""Sub-commands that run on the companion computer: their parser is built without
``homing bench``'s, whose options live in sim/ (importing the simulator and the batched
engine costs the companion's start-up time and memory for nothing)."""


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``homing`` argument parser with every sub-command (only the drone's own ones when
    ``command`` is one of :data:`ON_THE_DRONE`)."""
    parser = argparse.ArgumentParser(
        prog="homing",
        description="Bearing-only visual homing (Karimian & Tron) for multicopters: companion "
        "process, simulator and tools.",
    )
    from companion.resources import version  # noqa: PLC0415

    parser.add_argument("--version", action="version", version=f"homing {version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in SUBCOMMANDS:
        if command in ON_THE_DRONE and add is _add_bench:
            continue
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``homing`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["sim"]:
        # The simulator node owns its flags (and --help); hand the rest over unparsed.
        return cmd_sim(argparse.Namespace(rest=argv[1:]))
    parser = build_parser(argv[0] if argv else None)
    args = parser.parse_args(argv)
    try:
        code: int = args.func(args)
    except ConfigError as exc:
        print(f"homing {args.command}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ImportError as exc:
        from companion.extras import MissingExtra, extra_for  # noqa: PLC0415

        missing = exc if isinstance(exc, MissingExtra) else extra_for(exc)
        if missing is None:
            raise
        print(f"homing {args.command}: {missing}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"homing {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (`homing check ... | head`): not an error of ours. Point stdout
        # at /dev/null so that the interpreter's final flush does not raise again.
        import os  # noqa: PLC0415

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except ConnectionError as exc:  # after BrokenPipeError, one of its kind
        # A Zenoh session that cannot open (an address in use, a host that is not ours).
        print(f"homing {args.command}: {exc}", file=sys.stderr)
        return 1
    return code


if __name__ == "__main__":
    raise SystemExit(main())
