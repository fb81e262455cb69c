"""One run: the SITL, the links, the pilot's set-up, the bearings, the companion, the homing phase.

:func:`fly` sets everything up in order (a :class:`Phase` names the step an error happened in)
and registers each stop and close on the caller's :class:`contextlib.ExitStack`, so whatever
happens everything is stopped, in reverse order, before the run is measured. The Zenoh session
listens on a free loopback TCP port with multicast scouting off; the mission connects to it,
and the status the companion publishes comes back on it. :func:`watch` is the homing phase,
until the companion exits (plus ``--handover-wait-s``), ``--max-time-s`` after its first
HOMING, or the autopilot's heartbeat stops. :class:`RunRecord` keeps all a run gathered.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from bench.sitl import servo_mount
from bench.sitl.camera import CameraFeed, world_camera
from bench.sitl.companion import CompanionProcess, StatusLog
from bench.sitl.detect_process import DetectProcess
from bench.sitl.errors import SetupError
from bench.sitl.launch import Sitl, renice, unique_dir
from bench.sitl.link import AutopilotLink, Px4TruthLink
from bench.sitl.pilot import ArduPilotPilot, Pilot, Px4Pilot
from bench.sitl.render_camera import RenderFeed, start_render_chain
from bench.sitl.servo_lag import ServoDynamics
from bench.sitl.truth import TruthStore
from companion.config import ZenohConfig
from companion.errors import ConfigError
from sim.lockstep.world import World

log = logging.getLogger("sitl_flight")


class Phase:
    """Where the run is (reported with an error)."""

    def __init__(self) -> None:
        self.name = "set-up"

    def __call__(self, name: str) -> None:
        self.name = name
        log.info("--- %s", name)


class RunRecord:
    """Everything a run gathered, for :func:`bench.sitl.measure.measure` (filled in as it goes)."""

    def __init__(self, args: argparse.Namespace, world: World, files: dict[str, str]) -> None:
        self.args = args
        self.world = world
        self.files = files
        self.truth = TruthStore(args.autopilot)
        self.link: AutopilotLink | None = None
        self.pilot: Pilot | None = None
        self.statuses = StatusLog()
        self.camera: CameraFeed | RenderFeed | None = None
        self.detect: DetectProcess | None = None
        self.servo: servo_mount.ServoMountState | None = None
        self.companion: CompanionProcess | None = None
        self.companion_exit: int | None = None
        self.fly_started_s: float | None = None
        self.homing_end_s: float | None = None
        self.end_reason = ""
        self.hover_from_s: float | None = None
        self.engaged_boot_s: float | None = None
        """When the pilot handed control to the companion, s on the autopilot's boot clock."""
        self.interrupted = False
        self.renice_later: list[int] = []
        self.load_average: dict[str, list[float]] = {"start": [round(x, 2) for x in os.getloadavg()]}
        self.cpu_start = (time.process_time(), time.monotonic())
        self.cpu_percent: float | None = None

    def link_modes(self) -> list[tuple[float, str, bool]]:
        return list(self.link.modes) if self.link is not None else []

    def pilot_timeline(self) -> list[tuple[float, str]]:
        return list(self.pilot.timeline) if self.pilot is not None else []


def wait_for_boot_time(run: RunRecord, at_s: float | None) -> None:
    """``--engage-at-s``: wait until the autopilot's boot clock reads ``at_s`` (s) before the
    hand-over. PX4 SIH draws its sensor noise from ``rand()`` seeded once with 1234 at start
    (simulator_sih/sih.cpp), so its estimator's errors are nearly the same function of the
    boot clock in every flight: flights handed over at the same boot time meet the same
    errors, which pairs them (docs/sitl.md). A hand-over already later than ``at_s`` is logged."""
    if at_s is None or run.link is None or run.link.boot_unix_s is None:
        return
    now_boot = time.time() - run.link.boot_unix_s
    if now_boot > at_s:
        log.warning("--engage-at-s %.1f: the set-up took until %.1f s on the boot clock; handing "
                    "over now", at_s, now_boot)
        return
    log.info("waiting %.1f s to hand over at %.1f s on the autopilot's boot clock", at_s - now_boot, at_s)
    time.sleep(at_s - now_boot)


def took_over_boot_s(statuses: StatusLog, boot_unix_s: float | None) -> float | None:
    """The companion's first HOMING on the autopilot's boot clock (s, 0.01 s), or None (no boot
    clock, never HOMING): the hand-over where the pilot leaves the vehicle in the control mode
    (ArduCopter's GUIDED: :attr:`bench.sitl.pilot.Pilot.flies_on_start`)."""
    first = statuses.first(lambda s: s.state == "HOMING")
    if boot_unix_s is None or first is None:
        return None
    return round(first - boot_unix_s, 2)


def fly(run: RunRecord, zenoh_port: int, stack: contextlib.ExitStack, phase: Phase) -> None:
    """Set up and fly; ``stack`` stops and closes everything, in reverse order, whatever happens."""
    from companion.io.zenoh_bus import ZenohBus  # noqa: PLC0415

    args, world, files = run.args, run.world, run.files
    flavour = args.autopilot
    urls = [args.gcs_url, args.companion_url] + ([args.truth_url] if flavour == "px4" else [])
    if args.launch:
        phase("launch the SITL")
        run_dir = unique_dir(args.runs_dir / f"sitl_flight-{flavour}-{time.strftime('%Y%m%d-%H%M%S')}-"
                                             f"{os.getpid()}")
        launcher = args.ardupilot_launcher if flavour == "ardupilot" else args.px4_launcher
        sitl = Sitl(flavour, launcher, run_dir, urls)
        stack.callback(sitl.stop)
        files["sitl_run_dir"] = str(run_dir)
        if args.renice is not None:
            for pid in sitl.pids:
                renice(pid, args.renice)
            # PX4 starts most of its threads while it boots: renice those once it flies.
            run.renice_later = sitl.pids
    if args.renice is not None:
        renice(os.getpid(), args.renice)
    if args.mount == "servo":  # MNT1_TYPE needs a reboot (bench.sitl.servo_mount)
        phase("configure ArduCopter's servo mount")
        set_params = servo_mount.configure(args.gcs_url)
        log.info("servo mount: %d parameters set, SITL rebooted", len(set_params))
    phase("connect")
    run.truth = truth = TruthStore(flavour)
    run.link = link = AutopilotLink(args.gcs_url, flavour, truth if flavour == "ardupilot" else None, 30.0,
                                    args.gcs_peer)
    stack.callback(link.close)
    if args.mount == "servo":
        dynamics = ServoDynamics(args.servo_slew_deg_s, args.servo_delay_ms / 1000.0)
        run.servo = servo = servo_mount.ServoMountState(
            link, gimbal_frame=args.gimbal_frame, dynamics=dynamics,
            stream_hz=getattr(args, "attitude_hz", None) or servo_mount.STREAM_HZ,
            model=(ServoDynamics(args.detect_servo[0], args.detect_servo[1] / 1000.0)
                   if getattr(args, "detect_servo", None) is not None else None))
        for kind in ("SERVO_OUTPUT_RAW", "GIMBAL_DEVICE_ATTITUDE_STATUS", "ATTITUDE"):
            link.taps[kind] = servo.tap
        servo.wait_up(30.0)
    if flavour == "px4":
        truth_link = Px4TruthLink(args.truth_url, truth, args.truth_hz, args.truth_peer)
        stack.callback(truth_link.close)
    pilot: Pilot = (ArduPilotPilot if flavour == "ardupilot" else Px4Pilot)(link, truth, args)
    run.pilot = pilot
    if not args.launch:
        stack.callback(pilot.finish)  # a launched SITL is killed; a user's is left holding

    phase("arm and take off")
    pilot.prepare()
    for pid in run.renice_later:
        renice(pid, args.renice)
    run.hover_from_s = pilot.airborne_s
    phase("fly to the start")
    pilot.fly_to_start(world.start_m)

    phase("bearings and companion")
    cfg = ZenohConfig(mode="peer", connect=[], listen=[f"tcp/127.0.0.1:{zenoh_port}"],
                      bearings_key=world.mission.zenoh.bearings_key,
                      status_key=world.mission.zenoh.status_key)
    try:
        bus = ZenohBus(cfg, subscribe_bearings=False)
    except (ConnectionError, ConfigError) as exc:
        raise SetupError(f"Zenoh session on tcp/127.0.0.1:{zenoh_port}: {exc}") from exc
    stack.callback(bus.close)
    statuses = run.statuses
    zenoh = args.mission_in_force.zenoh  # the keys in force (the file may leave them out)
    bus.subscribe(zenoh.status_key, statuses.decode)
    key = zenoh.bearings_key
    if args.camera == "render":  # frames -> homing detect -> bearings (bench.sitl.render_camera)
        run.camera = start_render_chain(run, bus, stack, zenoh_port)
    else:
        feed = CameraFeed(world_camera(world, args.seed), truth, lambda payload: bus.put(key, payload),
                          world.camera.latency_ms / 1000.0)
        stack.callback(feed.close)
        run.camera = feed
    if pilot.flies_on_start:  # ArduCopter: the companion homes as soon as it runs (GUIDED)
        wait_for_boot_time(run, args.engage_at_s)
    companion = CompanionProcess(Path(files["mission"]), Path(files["flight_log"]),
                                 Path(files["companion_stderr"]))
    run.companion = companion
    run.fly_started_s = companion.started_s

    def stop_companion() -> None:
        run.companion_exit = companion.stop()

    stack.callback(stop_companion)
    phase("hand control to the companion")
    if not pilot.flies_on_start:  # PX4: the pilot's OFFBOARD request below is the hand-over
        wait_for_boot_time(run, args.engage_at_s)
    pilot.engage(statuses, companion)
    if run.servo is not None:  # the companion aims the mount from now on (holds the last aim)
        run.servo.pilot_points = False
    if link.boot_unix_s is not None and not pilot.flies_on_start:
        run.engaged_boot_s = round(time.time() - link.boot_unix_s, 2)
        log.info("control handed over %.2f s after the autopilot booted", run.engaged_boot_s)
    phase("homing")
    try:
        watch(run, companion)
    except KeyboardInterrupt:
        run.interrupted = True
        run.homing_end_s = run.homing_end_s or time.time()
        run.end_reason = run.end_reason or "interrupted"
        log.error("interrupted: stopping the companion and the SITL, then measuring what was flown")
    if pilot.flies_on_start:  # the hand-over was the companion's first HOMING
        run.engaged_boot_s = took_over_boot_s(run.statuses, link.boot_unix_s)
        log.info("the companion took over %s s after the autopilot booted", run.engaged_boot_s)
    stop_companion()
    run.load_average["end"] = [round(x, 2) for x in os.getloadavg()]
    cpu0, wall0 = run.cpu_start
    run.cpu_percent = round(100.0 * (time.process_time() - cpu0) / max(1e-9, time.monotonic() - wall0), 1)
    if run.companion_exit is not None and run.homing_end_s is None:
        run.homing_end_s = time.time()


def watch(run: RunRecord, companion: CompanionProcess) -> None:
    """The homing phase: until the companion exits (plus the hand-over wait) or --max-time-s."""
    args, pilot, link = run.args, run.pilot, run.link
    assert pilot is not None and link is not None
    engaged = time.time()
    t0: float | None = None
    next_print = 0.0
    tty = sys.stderr.isatty()
    while True:
        pilot.tick()
        now = time.time()
        if t0 is None:
            t0 = run.statuses.first(lambda s: s.state == "HOMING")
            if t0 is None and now - engaged > 30.0:
                got = run.statuses.latest()
                run.homing_end_s, run.end_reason = now, "no HOMING within 30 s"
                log.error("the companion did not start homing within 30 s (state %s)",
                          got[1].state if got else "no status")
                return
        code = companion.poll()
        if code is not None and companion.exited_s is not None:
            if run.homing_end_s is None:
                run.homing_end_s, run.end_reason = companion.exited_s, f"companion exited {code}"
            if now - companion.exited_s >= args.handover_wait_s:
                return
        elif t0 is not None and now - t0 > args.max_time_s:
            run.homing_end_s, run.end_reason = now, f"max time {args.max_time_s:g} s"
            log.info("max time reached; stopping the companion")
            return
        if not link.alive(5.0):
            run.homing_end_s, run.end_reason = now, "autopilot heartbeat lost"
            log.error("the autopilot's heartbeat stopped")
            return
        if now >= next_print:
            next_print = now + (0.5 if tty else 2.0)
            print(("\r" if tty else "") + progress(run, now - (t0 if t0 is not None else engaged)),
                  end="" if tty else "\n", file=sys.stderr, flush=True)
        time.sleep(0.05)


def progress(run: RunRecord, t_rel: float) -> str:
    """The live line: time, companion state, autopilot mode, distance, speed, landmarks, angle."""
    truth = run.truth.latest()
    got = run.statuses.latest()
    home = run.world.home_m
    dist = float(np.linalg.norm(truth.position_m - home)) if truth else math.nan
    speed = float(np.linalg.norm(truth.velocity_m_s)) if truth else math.nan
    st = got[1] if got else None
    mode = run.link.snapshot().mode if run.link is not None else None
    angle = st.angle_to_home_deg if st is not None and st.angle_to_home_deg is not None else math.nan
    return (f"t={t_rel:6.1f} s  {st.state if st else 'starting':<9} {mode or '-':<11}"
            f" {dist:6.2f} m from home  {speed:4.2f} m/s  landmarks {','.join(st.visible) if st else '-'}"
            f"  angle {angle:5.2f} deg")
