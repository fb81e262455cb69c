"""The command line of ``bench/sitl_flight.py``: options, the run's files, the exit status.

Exit status: 0 when the companion declared arrival within the arrival radius, the autopilot
reached the hand-over mode and the companion exited 0 without a traceback; 1 when the flight
ran but one of those failed (the summary says which); 2 for bad options, scenario or mission;
3 when the SITL or the set-up failed (each step has a time-out and says what it waited for);
130 on Ctrl-C. With ``--json`` the figures (or the error and the phase it happened in) are
written in every case.

With ``--runs N`` the flights run one after the other, each from a fresh SITL, each with its
files (and its summary JSON) in ``OUT/run-I``; then the table of :mod:`bench.sitl.runs` and its
verdict are printed, and ``--json`` holds the table and every summary. Exit status: 0 when every
run met the targets, 2 for bad options, 130 on Ctrl-C (no further run starts), 1 otherwise.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import signal
import socket
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from bench.sitl import REPO
from bench.sitl.errors import SetupError
from bench.sitl.flight import Phase, RunRecord, fly
from bench.sitl.launch import FLAVOURS, SITL_DIR
from bench.sitl.measure import measure, verdict
from bench.sitl.render_camera import add_detect_endpoint, chain_summary
from bench.sitl.report import print_summary, save_samples, write_json
from bench.sitl.runs import TARGETS, RunRow, misses, row_from_summary, summary_line, table_lines
from bench.sitl.scenario import DEFAULT_HOME, DEFAULT_START, build_mission_raw, build_scenario
from companion.config import build_mission
from companion.errors import ConfigError
from sim.demo import free_port

log = logging.getLogger("sitl_flight")

ATTITUDE_SIGMA_DEG = 0.6
"""``--mount servo``'s default ``attitude.sigma_deg`` (deg), derived where the option is made."""


def parse_vec(text: str) -> list[float]:
    """``N,E,D`` -> three finite floats."""
    parts = [float(x) for x in text.replace(" ", "").split(",")]
    if len(parts) != 3 or not all(math.isfinite(x) for x in parts):
        raise argparse.ArgumentTypeError(f"expected N,E,D (three numbers), got {text!r}")
    return parts


def parse_landmark(text: str) -> tuple[str, list[float]]:
    """``ID=N,E,D`` -> (id, position)."""
    name, sep, rest = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected ID=N,E,D, got {text!r}")
    return name, parse_vec(rest)


def parse_set(text: str) -> tuple[list[str], Any]:
    """``KEY=VALUE`` -> (dotted key's parts, the value read as YAML)."""
    key, sep, value = text.partition("=")
    if not sep or not key or any(not p for p in key.split(".")):
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE with a dotted mission key, got {text!r}")
    return key.split("."), yaml.safe_load(value)


def parse_peer(text: str) -> tuple[str, int] | None:
    """``127.0.0.1:PORT`` -> (host, port); empty -> None (accept any sender)."""
    if not text:
        return None
    host, _, port = text.rpartition(":")
    if host != "127.0.0.1" or not port.isdigit():
        raise argparse.ArgumentTypeError(f"expected 127.0.0.1:PORT, got {text!r}")
    return host, int(port)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="bench/sitl_flight.py",
                                description="Fly homing fly against ArduCopter or PX4 SITL and measure it.",
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--autopilot", choices=sorted(FLAVOURS), required=True)
    how = p.add_mutually_exclusive_group()
    how.add_argument("--launch", dest="launch", action="store_true", default=True,
                     help="start the SITL in a fresh run directory and kill it at the end")
    how.add_argument("--connect", dest="launch", action="store_false",
                     help="use a SITL that is already running (left running, in a hold mode)")
    p.add_argument("--ardupilot-launcher", type=Path, default=FLAVOURS["ardupilot"]["launcher"])
    p.add_argument("--px4-launcher", type=Path, default=FLAVOURS["px4"]["launcher"])
    p.add_argument("--runs-dir", type=Path, default=SITL_DIR / "runs",
                   help="where --launch makes the fresh run directory")
    p.add_argument("--gcs-url", default=None, help="the pilot's link (default per autopilot: "
                   "tcp:127.0.0.1:5760 / udpin:127.0.0.1:14550)")
    p.add_argument("--companion-url", default=None, help="the companion's mavlink.url (default "
                   "tcp:127.0.0.1:5762 / udpin:127.0.0.1:14540)")
    p.add_argument("--truth-url", default=FLAVOURS["px4"]["truth"],
                   help="PX4 only: the SIH link carrying HIL_STATE_QUATERNION")
    p.add_argument("--truth-hz", type=float, default=50.0, help="truth message rate asked for")
    p.add_argument("--gcs-peer", default="auto", metavar="127.0.0.1:PORT",
                   help="udpin GCS link: the only sender accepted (auto: PX4's 127.0.0.1:18570 with the "
                        "default --gcs-url; '' accepts any)")
    p.add_argument("--truth-peer", type=parse_peer, default=("127.0.0.1", 19450),
                   metavar="127.0.0.1:PORT", help="PX4 SIH link: the only sender accepted")
    g = p.add_argument_group("scenario (NED metres about the takeoff point; z = 0 is the ground)")
    g.add_argument("--world", type=Path, default=None,
                   help="take landmarks, home, start, camera.fov_deg and mission from a world file")
    g.add_argument("--landmark", type=parse_landmark, action="append", default=[], metavar="ID=N,E,D",
                   help="a landmark (repeat; replaces the default four)")
    g.add_argument("--home", type=parse_vec, default=None, metavar="N,E,D",
                   help=f"home (default {DEFAULT_HOME})")
    g.add_argument("--start", type=parse_vec, default=None, metavar="N,E,D",
                   help=f"start (default {DEFAULT_START}, 11.5 m from home)")
    g.add_argument("--fov-deg", type=float, default=None, help="camera FOV (default 90)")
    g.add_argument("--noise-deg", type=float, default=0.0, help="bearing noise per axis, 1 sigma")
    g.add_argument("--rate-hz", type=float, default=30.0, help="camera frame rate")
    g.add_argument("--latency-ms", type=float, default=0.0, help="capture -> publish delay")
    g.add_argument("--dropout", type=float, default=0.0, help="probability a landmark is missed")
    g.add_argument("--seed", type=int, default=0, help="camera noise seed")
    g.add_argument("--camera", choices=("truth", "render"), default="truth",
                   help="truth: bearings computed from the SITL's truth; render: frames rendered from "
                        "it, through homing detect (docs/sitl.md)")
    g.add_argument("--marker-size-m", type=float, default=2.0,
                   help="--camera render: the markers' edge on the ground")
    g.add_argument("--mount", choices=("gimbal", "body", "servo"), default="gimbal",
                   help="--camera render: a gimbal aimed at the landmarks (played by the bench on "
                        "MAVLink); a camera fixed to the airframe looking down with the attitude "
                        "from the autopilot's ATTITUDE (ArduCopter only); or ArduCopter's own servo "
                        "gimbal (MNT1_TYPE 1, set at launch), aimed by the companion's gimbal "
                        "commands, rendered from its servo outputs, its attitude from the "
                        "autopilot's GIMBAL_DEVICE_ATTITUDE_STATUS (ArduCopter only, with --launch)")
    g.add_argument("--gimbal-frame", choices=("body", "horizon"), default="body",
                   help="--mount servo: how homing detect reads ArduCopter's gimbal report "
                        "(camera file attitude.gimbal_frame): body, the servo angles relative to the "
                        "airframe (what the servo mount reports), composed with ATTITUDE; horizon, "
                        "as its flags say (roll and pitch from the horizon)")
    # Derived, not chosen (2026-12-24; docs/results.md "the servo gimbal's attitude sigma"):
    # over 5 flights with instant servos (python -m bench.sitl.attitude_sigma OUT/run-*), the
    # bearing errors ArduCopter's report causes (the true camera against the one the report
    # implies, turned onto each landmark in view, every frame the detector got) had p80
    # 0.66-1.14 deg per flight; the project's rule (docs/detect.md: >= 80 % of bearing errors
    # within 2 published sigma) takes sigma >= p80 / 2 = 0.33-0.57 deg; the worst flight's
    # 0.569 rounded up to 0.05 deg is 0.6 (each flight 85-95 % within 2 sigma; homing alone
    # 94-100 %, the hover before it, where the EKF's yaw is worst, 75-88 %).
    g.add_argument("--attitude-sigma-deg", type=float, default=ATTITUDE_SIGMA_DEG,
                   help="--mount servo: the detector's attitude.sigma_deg, the uncertainty of "
                        "ArduCopter's gimbal report added to each bearing's (derived from 5 "
                        "flights: 80 %% of the bearing errors it causes within 2 sigma in each; "
                        "docs/sitl.md)")
    g.add_argument("--attitude-hz", type=float, default=None, metavar="HZ",
                   help="--camera render: the rate homing detect asks for the gimbal report and "
                        "ATTITUDE at (camera file attitude.request_hz; default --rate-hz) and, with "
                        "--mount servo, the bench for the servo outputs (default 30)")
    g.add_argument("--servo-slew-deg-s", type=float, default=math.inf, metavar="DEG_S",
                   help="--mount servo: the servos turn at most this fast (deg/s; inf: SITL's "
                        "instant servos; a hobby servo under a camera: 60-300); the rendered camera "
                        "follows, ArduCopter's report does not (bench/sitl/servo_lag.py)")
    g.add_argument("--servo-delay-ms", type=float, default=0.0, metavar="MS",
                   help="--mount servo: the servos start this long after the pulse changes (ms; "
                        "typically 20-50)")
    g.add_argument("--detect-servo-model", action=argparse.BooleanOptionalAction, default=False,
                   help="--mount servo: give homing detect the servos' model (camera file "
                        "attitude.servo_slew_deg_s / servo_delay_ms = --servo-slew-deg-s / "
                        "--servo-delay-ms): it predicts the angles the servos have at each frame "
                        "from ArduCopter's demanded ones")
    g.add_argument("--detect-servo-slew-deg-s", type=float, default=None, metavar="DEG_S",
                   help="with --detect-servo-model: the model's slew instead of the servos' (a "
                        "model set off its servo)")
    g.add_argument("--detect-servo-delay-ms", type=float, default=None, metavar="MS",
                   help="with --detect-servo-model: the model's delay instead of the servos'")
    c = p.add_argument_group("companion")
    c.add_argument("--mission", type=Path, default=None,
                   help="base mission (default configs/missions/default.yaml; with --autopilot px4, "
                        "configs/missions/px4.yaml, so PX4's defaults fly)")
    c.add_argument("--set", type=parse_set, action="append", default=[], metavar="KEY=VALUE",
                   help="override a mission key, e.g. control.damping=1.0 (YAML value; repeat)")
    c.add_argument("--engage-at-s", type=float, default=None, metavar="S",
                   help="hand control to the companion when the autopilot's boot clock reads S s "
                        "(after the set-up; PX4 SIH's noise is seeded alike every boot, so flights "
                        "handed over at the same S meet the same estimator errors: docs/sitl.md)")
    c.add_argument("--max-time-s", type=float, default=200.0, help="bound of the homing phase")
    c.add_argument("--handover-wait-s", type=float, default=5.0,
                   help="watch this long after the companion exits (the hand-over)")
    p.add_argument("--start-tol-m", type=float, default=0.5, help="how close to the start counts")
    p.add_argument("--settle-s", type=float, default=3.0, help="how long still at the start")
    p.add_argument("--rc-centre", action=argparse.BooleanOptionalAction, default=True,
                   help="ArduCopter: RC override with centred sticks once airborne (LOITER holds)")
    p.add_argument("--renice", type=int, default=None, metavar="N",
                   help="nice value for the SITL, the companion and this script (e.g. -5 on a loaded "
                        "machine, where the SITL stalls; negative values need root)")
    p.add_argument("--runs", type=int, default=None, metavar="N",
                   help="fly N flights in a row, each from a fresh SITL (--launch), the camera seed "
                        "--seed, --seed + 1, ...; print a table of them and the verdict against the "
                        "targets (declared within 0.3 m, under 0.2 m/s, within 60 s); files in "
                        "OUT/run-I, --json holds them all, --plot gets -I before its suffix")
    p.add_argument("--out", type=Path, default=None, help="output folder (default out/sitl/AUTOPILOT-TIME)")
    p.add_argument("--json", type=Path, default=None, metavar="OUT", help="write the summary as JSON")
    p.add_argument("--plot", type=Path, default=None, metavar="PNG", help="episode plot")
    args = p.parse_args(argv)
    fl = FLAVOURS[args.autopilot]
    try:
        if args.gcs_peer == "auto":
            # px4-rc.mavlink: the GCS link sends from udp_gcs_port_local = 18570 + instance.
            px4_default = args.gcs_url is None and args.autopilot == "px4"
            args.gcs_peer = ("127.0.0.1", 18570) if px4_default else None
        else:
            args.gcs_peer = parse_peer(args.gcs_peer)
    except argparse.ArgumentTypeError as exc:
        p.error(f"--gcs-peer: {exc}")
    args.gcs_url = args.gcs_url or fl["gcs"]
    args.companion_url = args.companion_url or fl["companion"]
    for key in ("gcs_url", "companion_url", "truth_url"):
        url = str(getattr(args, key))
        if not url.startswith(("tcp:127.0.0.1:", "udpin:127.0.0.1:", "udpout:127.0.0.1:")):
            p.error(f"--{key.replace('_', '-')} {url}: only loopback (127.0.0.1) endpoints are allowed")
    if args.runs is not None and (args.runs < 1 or not args.launch):
        p.error("--runs N needs N >= 1 and --launch (each run flies a fresh SITL)")
    if args.mount == "body" and (args.camera != "render" or args.autopilot != "ardupilot"):
        p.error("--mount body needs --camera render and --autopilot ardupilot")
    if args.mount == "servo" and (args.camera != "render" or args.autopilot != "ardupilot"
                                  or not args.launch):
        p.error("--mount servo needs --camera render, --autopilot ardupilot and --launch "
                "(the mount is configured at launch)")
    if (not args.servo_slew_deg_s > 0 or not 0 <= args.servo_delay_ms < math.inf
            or ((args.servo_slew_deg_s != math.inf or args.servo_delay_ms) and args.mount != "servo")):
        p.error("--servo-slew-deg-s must be > 0 and --servo-delay-ms >= 0, both with --mount servo")
    if args.detect_servo_model and args.mount != "servo":
        p.error("--detect-servo-model needs --mount servo")
    model_set = (args.detect_servo_slew_deg_s, args.detect_servo_delay_ms)
    if any(v is not None for v in model_set) and not args.detect_servo_model:
        p.error("--detect-servo-slew-deg-s / --detect-servo-delay-ms need --detect-servo-model")
    if ((args.detect_servo_slew_deg_s is not None and not args.detect_servo_slew_deg_s > 0)
            or (args.detect_servo_delay_ms is not None and not 0 <= args.detect_servo_delay_ms < math.inf)):
        p.error("--detect-servo-slew-deg-s must be > 0 and --detect-servo-delay-ms >= 0")
    args.detect_servo = (
        (args.detect_servo_slew_deg_s if args.detect_servo_slew_deg_s is not None else args.servo_slew_deg_s,
         args.detect_servo_delay_ms if args.detect_servo_delay_ms is not None else args.servo_delay_ms)
        if args.detect_servo_model else None)  # (slew deg/s, delay ms) of the detector's model
    if args.attitude_hz is not None and not args.attitude_hz > 0:
        p.error("--attitude-hz must be > 0")
    if args.rate_hz <= 0 or args.noise_deg < 0 or args.latency_ms < 0 or not 0 <= args.dropout < 1:
        p.error("--rate-hz must be > 0, --noise-deg and --latency-ms >= 0, --dropout in [0, 1)")
    return args


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Run one flight, or ``--runs N`` in a row (module docstring); the exit status."""
    args = parse_args(argv)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out_dir: Path = args.out or REPO / "out" / "sitl" / f"{args.autopilot}-{stamp}"
    out_dir.mkdir(parents=True, exist_ok=True)
    if args.runs is None:
        return fly_once(args, out_dir, args.json, args.plot)[0]
    rows: list[RunRow] = []
    summaries: list[dict[str, Any]] = []
    seed, code = args.seed, 0
    for i in range(1, args.runs + 1):
        args.seed = seed + i - 1
        print(f"\n##### run {i} of {args.runs} (camera seed {args.seed})", flush=True)
        plot = args.plot.with_stem(f"{args.plot.stem}-{i}") if args.plot is not None else None
        code, summary = fly_once(args, out_dir / f"run-{i}", out_dir / f"run-{i}" / "summary.json", plot)
        if code == 2:
            return 2
        rows.append(row_from_summary(i, code, summary))
        summaries.append(summary)
        if code == 130:
            break
    args.seed = seed
    lines = [*table_lines(rows), "", summary_line(rows, args.runs)]
    print(f"\n=== {FLAVOURS[args.autopilot]['name']}: {len(rows)} of {args.runs} runs\n" + "\n".join(lines))
    print(f"files: {out_dir}")
    if args.json is not None:
        write_json(args.json, {"autopilot": args.autopilot, "runs_wanted": args.runs,
                               "targets": asdict(TARGETS), "table": [asdict(r) for r in rows],
                               "table_markdown": lines[:-2], "summary": lines[-1], "runs": summaries})
    if code == 130:
        return 130
    return 0 if not any(misses(r) for r in rows) and len(rows) == args.runs else 1


def fly_once(args: argparse.Namespace, out_dir: Path, json_path: Path | None,
             plot_path: Path | None) -> tuple[int, dict[str, Any]]:
    """One flight with its files in ``out_dir``: (the exit status of the module docstring, the
    summary dict, also written to ``json_path``)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        world = build_scenario(args)
        zenoh_port = free_port(socket.SOCK_STREAM)
        mission = build_mission_raw(args, world, zenoh_port)
        if args.camera == "render":
            args.detect_ports = add_detect_endpoint(mission)
    except (ConfigError, ValueError, OSError) as exc:
        print(f"sitl_flight: {exc}", file=sys.stderr)
        return 2, {}
    logging.basicConfig(level=logging.INFO, format="[%(relativeCreated)7.0f ms] %(message)s",
                        handlers=[logging.StreamHandler(sys.stderr),
                                  logging.FileHandler(out_dir / "sitl_flight.log", mode="w")],
                        force=True)
    args.mission_final = mission
    # What the companion flies: the file as written with every default (general or the
    # autopilot's) filled in; the bench reads the Zenoh keys and the hand-over from it.
    args.mission_in_force = build_mission(dict(mission), str(out_dir / "mission.yaml"))
    files = {"out": str(out_dir), "world": str(out_dir / "world.yaml"),
             "mission": str(out_dir / "mission.yaml"), "flight_log": str(out_dir / "flight.jsonl"),
             "companion_stderr": str(out_dir / "fly.stderr.txt"), "log": str(out_dir / "sitl_flight.log"),
             "samples": str(out_dir / "samples.json.gz")}
    Path(files["world"]).write_text(yaml.safe_dump(args.world_raw, sort_keys=False), encoding="utf-8")
    Path(files["mission"]).write_text(yaml.safe_dump(mission, sort_keys=False), encoding="utf-8")
    log.info("scenario: %d landmarks, home %s, start %s (%.2f m from home), FOV %g deg, noise %g deg, "
             "%g Hz, latency %g ms; files in %s", len(world.landmark_ids), world.home_m.tolist(),
             world.start_m.tolist(), float(np.linalg.norm(world.start_m - world.home_m)),
             world.camera.fov_deg, args.noise_deg, args.rate_hz, args.latency_ms, out_dir)
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    summary: dict[str, Any] = {}
    phase = Phase()
    run: RunRecord | None = None
    code = 3
    try:
        with contextlib.ExitStack() as stack:
            run = RunRecord(args, world, files)
            fly(run, zenoh_port, stack, phase)
        # Everything is stopped and closed here; the records stay.
        phase("measure")
        summary, rec = measure(run)
        if run.detect is not None:
            summary["detect"] = chain_summary(run)
            log.info("homing detect: %s", summary["detect"])
        why = verdict(summary, world.file.arrival_radius_m)
        if run.interrupted:
            why.append("interrupted")
        summary["success"] = not why
        summary["not_done"] = why
        code = 130 if run.interrupted else 0 if not why else 1
        if rec is not None and plot_path is not None:
            from sim.lockstep.plot import plot_episode  # noqa: PLC0415

            plot_episode(world, rec.trace, summary["metrics"], plot_path,
                         f"{FLAVOURS[args.autopilot]['name']} (sitl_flight)")
            files["plot"] = str(plot_path)
        save_samples(run, Path(files["samples"]))
    except SetupError as exc:
        log.error("sitl_flight: %s: %s", phase.name, exc)
        summary = {**summary, "error": str(exc), "phase": phase.name}
        code = 3
    except KeyboardInterrupt:
        log.error("sitl_flight: interrupted during %s; everything stopped", phase.name)
        summary = {**summary, "error": "interrupted", "phase": phase.name}
        code = 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    if run is not None and "modes" not in summary:
        summary["modes"] = [{"t_unix": round(t, 2), "mode": m, "armed": a} for t, m, a in run.link_modes()]
        summary["pilot"] = [{"t_unix": round(t, 2), "what": w} for t, w in run.pilot_timeline()]
    summary["files"] = files
    summary["scenario"] = {"landmarks": {k: list(v) for k, v in zip(world.landmark_ids,
                                                                      world.landmarks_m.tolist(),
                                                                      strict=True)},
                           "home": world.home_m.tolist(), "start": world.start_m.tolist(),
                           "fov_deg": world.camera.fov_deg, "noise_deg": args.noise_deg,
                           "rate_hz": args.rate_hz, "latency_ms": args.latency_ms,
                           "dropout": args.dropout, "seed": args.seed,
                           "set": {".".join(k): v for k, v in args.set}}
    if run is not None:
        summary["engaged_at_boot_s"] = run.engaged_boot_s
    if "metrics" in summary:
        print_summary(summary, summary["not_done"])
    print(f"files: {out_dir}")
    if json_path is not None:
        write_json(json_path, summary)
    return code, summary
