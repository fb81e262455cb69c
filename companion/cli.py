"""``homing``: the one console script and its sub-commands (docs/interfaces.md, "The command").

A bad file or flag gets one line on stderr naming the key and the reason,
and exit status 2 (argparse does the same for flags).

``homing fly``'s flags and command are in companion.cli_fly, ``homing check``'s printout of a
mission in companion.cli_report, what several commands share in companion.cli_common; the
commands that reach into sim/ stay here (the only module of companion/ that does, lazily).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from companion.cli_common import (
    add_set_flag,
    config_path,
    print_summary,
    read_kind,
    write_json,
)
from companion.cli_fly import add_parser as _add_fly
from companion.cli_fly import cmd_fly
from companion.errors import ConfigError

__all__ = ["EXIT_BAD_INPUT", "ON_THE_DRONE", "SUBCOMMANDS", "add_set_flag", "build_parser",
           "cmd_check", "cmd_demo", "cmd_fly", "cmd_sim", "cmd_simulate", "main"]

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
    p.add_argument("--secure", action="store_true",
                   help="every Zenoh link over mutual TLS, with certificates made (openssl) in "
                        "DIR/certs, the companion taking bearings only from the certificate "
                        "named camera, and every MAVLink link signed with DIR/mavlink.key "
                        "(docs/security.md)")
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
    world = config_path(args.world) if args.world else shipped("worlds", "default.yaml")
    raw = read_kind(world, "demo", "world")
    sets = [parse_set(text) for text in args.sets]
    validated(lambda r: build_world(r, str(world), world.resolve().parent), raw, str(world), sets)
    plot = args.plot or args.out / "demo.png"
    log = args.log or [args.out / "flight.jsonl", args.out / "flight.mcap"]
    from companion.logs.sink import log_format  # noqa: PLC0415

    for path in log:
        log_format(path)
    print(f"homing demo: {world}: mock autopilot + camera (homing sim) and companion "
          f"(homing fly) as separate processes over loopback UDP and Zenoh", file=sys.stderr)
    security = None
    if args.secure:
        from sim.demo import DemoSecurity  # noqa: PLC0415

        security = DemoSecurity.make(args.out)
        print(f"homing demo: Zenoh over mutual TLS (certificates in {security.certs}), MAVLink "
              f"signed ({security.key_file})", file=sys.stderr)
    m = run_demo(world, args.out, plot=plot, log=log, json_out=args.json, camera=args.camera,
                 world_overrides=nested(sets) or None, foxglove=args.foxglove, security=security)
    print_summary(str(world), m)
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

    args.file = config_path(args.file)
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
    from companion.cli_report import print_mission  # noqa: PLC0415

    print_mission(mission)
    if "start" in raw and world.vehicle.model == "unicycle" and mission.safety_on:
        print("  (the safety filter is not flown on this world: its unicycle vehicle is driven "
              "from the field by eq. (unicycle), not by an acceleration)")
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    """``homing simulate WORLD``: one lockstep episode; metrics, optional plot."""
    from sim.lockstep.engine import EpisodeSpec, run_episode  # noqa: PLC0415

    if args.plot is not None:
        from companion.extras import require  # noqa: PLC0415

        require("matplotlib", "--plot")
    from companion.overrides import parse_set, validated  # noqa: PLC0415
    from sim.lockstep.world import build_world  # noqa: PLC0415

    path = args.world = config_path(args.world)
    raw = read_kind(path, "simulate", "world")
    world = validated(lambda r: build_world(r, str(path), path.resolve().parent), raw,
                      str(path), [parse_set(text) for text in args.sets])
    seed = world.file.seed if args.seed is None else args.seed
    spec = EpisodeSpec(world=world, seed=seed, law=args.controller, bearing_filter=args.filter,
                       keep_trace=args.plot is not None)
    result = run_episode(spec)
    m = result.metrics
    print_summary(str(args.world), m)
    if args.json is not None:
        write_json(args.json, m)
    if args.plot is not None:
        from sim.lockstep.plot import plot_episode  # noqa: PLC0415

        plot_episode(world, result.trace, m, args.plot, f"{args.world.name} ({args.controller})")
        print(f"plot: {args.plot}")
    return 0 if m["arrived"] else 1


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
