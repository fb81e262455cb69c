"""``homing demo [WORLD]``: simulator and companion as separate processes over real sockets.

The demo picks free loopback ports, writes a copy of the world (endpoints
replaced) and the companion's mission (home bearings from the world's truth,
endpoints to match) into the output folder, then starts::

    homing sim  WORLD' --truth-out udp:127.0.0.1:T     (mock autopilot + Zenoh camera)
    homing fly  MISSION' --log LOG [--log LOG2]         (the companion, as on the drone)

MAVLink goes over loopback UDP, bearings and status over loopback Zenoh
(multicast scouting off). The demo itself watches (the sim's truth stream:
position, for the distance and the metrics; the companion's status on Zenoh:
state, landmarks in view) and plays the pilot on a ground-station link of the
sim (:class:`sim.pilot.DemoPilot`: on PX4 it selects OFFBOARD once the
companion streams, as a pilot does). It prints a live progress line,
stops both processes at arrival, at ``max_time_s`` or on Ctrl-C (the
companion first, with SIGINT, so it brakes with zero-velocity setpoints),
and leaves no process behind. Then the docs/interfaces.md metrics, the plot
(as ``homing simulate`` draws it) and the companion's flight logs (JSONL, MCAP).
"""

from __future__ import annotations

import contextlib
import json
import math
import select
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import msgspec
import numpy as np
import yaml

from companion.config import ZenohConfig, ZenohTls
from companion.core.measurement import in_cone
from companion.logs.truth import TruthLog
from companion.protocol.bearing_codec import StatusMessage, decode_status
from sim.lockstep.metrics import EpisodeRecorder, fov_margin_deg
from sim.lockstep.world import World, load_world
from sim.pilot import DemoPilot

FINISH_GRACE_S = 5.0
"""Simulated seconds the demo keeps watching after the companion exits (the hand-over)."""


def free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@dataclass(frozen=True)
class DemoPorts:
    """The loopback ports one demo run uses."""

    mavlink_udp: int
    sim_zenoh_tcp: int
    fly_zenoh_tcp: int
    truth_udp: int
    pilot_udp: int


Hook = Callable[["Watcher", DemoPorts], None]


@dataclass(frozen=True)
class DemoSecurity:
    """``homing demo --secure`` (docs/security.md): every Zenoh link over mutual TLS, with
    certificates of one CA in ``certs``: ``companion`` (``homing fly``, which takes bearings
    only from the certificate named ``camera``: access control), ``camera`` (who publishes
    the bearings: the simulator's camera, or ``homing detect`` with ``--camera render``),
    ``simulator`` (the rendered images' publisher) and ``ground`` (the demo's own status
    reader); and every MAVLink link signed with ``key_file`` (the companion's, the demo
    pilot's, the detector's attitude link)."""

    certs: Path
    key_file: Path

    NODES = ("companion", "camera", "simulator", "ground")

    @classmethod
    def make(cls, out_dir: Path) -> DemoSecurity:
        """Make the nodes' certificates in ``out_dir``/certs, by the CA there (made first if
        there is none, as ``homing certs`` does; openssl), and a signing key
        ``out_dir``/mavlink.key (kept if there)."""
        from companion.certs import make_certs, write_signing_key  # noqa: PLC0415

        certs = out_dir / "certs"
        make_certs(certs, list(cls.NODES), force=True)
        key = out_dir / "mavlink.key"
        if not key.exists():
            write_signing_key(key)
        return cls(certs, key)

    def signing_key(self) -> bytes:
        from companion.io.mavlink_link import load_signing_key  # noqa: PLC0415

        return load_signing_key(self.key_file)

    def node(self, name: str) -> dict[str, str]:
        """The ``zenoh.tls`` section of node ``name``."""
        return {"ca": str(self.certs / "ca.pem"), "cert": str(self.certs / f"{name}.pem"),
                "key": str(self.certs / f"{name}.key")}

    def zenoh_tls(self, name: str) -> ZenohTls:
        """:meth:`node` as the config struct (a session the demo opens itself)."""
        return ZenohTls(ca=str(self.certs / "ca.pem"), cert=str(self.certs / f"{name}.pem"),
                        key=str(self.certs / f"{name}.key"))


def endpoint(security: DemoSecurity | None, port: int) -> str:
    """The demo's Zenoh endpoint on 127.0.0.1:``port``: ``tls/`` with ``homing demo --secure``."""
    return f"{'tls' if security is not None else 'tcp'}/127.0.0.1:{port}"


def merge(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``overrides`` merged in, recursively for nested mappings."""
    out = dict(base)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


@dataclass
class DemoFiles:
    """Where the demo writes what it runs and what it measured."""

    out_dir: Path
    world: Path
    mission: Path
    log: Path
    plot: Path | None
    json: Path | None
    more_logs: list[Path] = field(default_factory=list)
    """Further flight logs (``homing fly --log`` again: an MCAP beside the JSONL)."""
    sim_log: Path = field(init=False)
    fly_log: Path = field(init=False)
    truth: Path = field(init=False)
    """The simulator's truth as MCAP (companion.logs.truth), beside the flight log."""

    def __post_init__(self) -> None:
        self.sim_log = self.out_dir / "sim.stderr.txt"
        self.fly_log = self.out_dir / "fly.stderr.txt"
        self.truth = self.out_dir / "truth.mcap"


def write_inputs(world: World, files: DemoFiles, mav_port: int, zenoh_port: int,
                 fly_zenoh_port: int, world_overrides: dict[str, Any] | None = None,
                 security: DemoSecurity | None = None, sim_node: str = "camera") -> None:
    """The world copy and the companion's mission, with the demo's endpoints.

    The simulator listens on ``zenoh_port`` (the companion connects for the
    bearings); the companion listens on ``fly_zenoh_port`` (the demo connects
    for its status: Zenoh peers do not route for each other). ``security``: every endpoint
    ``tls/``, the simulator's certificate ``sim_node``'s (:class:`DemoSecurity`).
    """
    raw = msgspec.to_builtins(world.file)
    raw["mission"] = str(world.mission_path)
    raw = merge(raw, world_overrides or {})
    # The demo owns the endpoints: overrides change the world, not where it is served.
    raw["mavlink"]["url"] = f"udpout:127.0.0.1:{mav_port}"
    raw["zenoh"] = {"listen": [endpoint(security, zenoh_port)], "connect": [],
                    **({"tls": security.node(sim_node)} if security is not None else {})}
    files.world.write_text(yaml.safe_dump(raw, sort_keys=False), encoding="utf-8")
    world = load_world(files.world)  # the mission follows the overridden world (flavour, file)
    mission = msgspec.to_builtins(world.mission.file)
    mission["mavlink"]["url"] = f"udpin:127.0.0.1:{mav_port}"
    mission["mavlink"]["autopilot"] = world.file.mavlink.flavour
    mission["zenoh"].update({"mode": "peer", "connect": [endpoint(security, zenoh_port)],
                             "listen": [endpoint(security, fly_zenoh_port)]})
    if security is not None:
        mission["zenoh"].update({"tls": security.node("companion"),
                                 "access_control": {"bearings_from": ["camera"]}})
        mission["mavlink"]["signing_key_file"] = str(security.key_file)
    files.mission.write_text(yaml.safe_dump(mission, sort_keys=False), encoding="utf-8")


def _spawn(args: list[str], stderr: IO[str]) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-m", "companion.cli", *args],
                            stdout=subprocess.DEVNULL, stderr=stderr, stdin=subprocess.DEVNULL)


def _stop(proc: subprocess.Popen[bytes], sig: int, wait_s: float) -> int | None:
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            proc.send_signal(sig)
        try:
            proc.wait(wait_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    return proc.returncode


def companion_failure(exit_status: int | None, stderr_path: Path,
                      stopped_by: int | None = None) -> str | None:
    """Why the companion run counts as failed, or None: a non-zero exit status, or a Python
    traceback on its stderr (an exception that a thread or a handler printed and survived is
    still a bug a user must see). ``stopped_by``: the signal the caller ended it with; its
    exit status 128 + signal (``homing fly``'s answer to it) is then no failure."""
    reasons = []
    expected = {0, None} if stopped_by is None else {0, None, 128 + stopped_by}
    if exit_status not in expected:
        reasons.append(f"exit status {exit_status}")
    try:
        text = stderr_path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        text = ""
    if "Traceback (most recent call last)" in text:
        reasons.append("a traceback on stderr")
    return " and ".join(reasons) if reasons else None


class Watcher:
    """Truth stream + companion status -> metrics and the progress line."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.rec = EpisodeRecorder(world.home_m, world.file.arrival_radius_m, keep_trace=True)
        self.status: StatusMessage | None = None
        self.t_s = 0.0
        self.distance_m = math.nan
        self.frame_period_s = 1.0 / world.camera.rate_hz
        self._next_frame_s = 0.0
        self._accel = np.zeros(3)
        self.position = world.start_m
        self.speed_m_s = 0.0
        self.sim_start_unix: float | None = None
        self.truth_log: list[tuple[float, float, float, float]] = []
        """(sim t, UNIX stamp, distance to home, speed) per truth sample, for tests."""
        self.modes: list[tuple[float, str, bool]] = []
        """(sim t, mode, armed) at every change the truth stream shows."""

    def on_status(self, status: StatusMessage) -> None:
        self.status = status
        self._accel = np.asarray(status.accel_cmd_ned_m_s2, dtype=np.float64)
        if status.extra.get("declared") and self.rec.declared_time_s is None:
            self.rec.declare(self.t_s, self.position)
        self.rec.setpoints_sent = int(status.extra.get("setpoints_sent", 0))
        self.rec.bearing_msgs_rejected = int(status.extra.get("bearing_msgs_rejected", 0))

    def on_truth(self, msg: dict[str, Any]) -> None:
        t = float(msg["t"])
        pos = np.asarray(msg["position"], dtype=np.float64)
        vel = np.asarray(msg["velocity"], dtype=np.float64)
        self.t_s, self.position = t, pos
        self.distance_m = float(np.linalg.norm(pos - self.world.home_m))
        self.speed_m_s = float(np.linalg.norm(vel))
        if self.sim_start_unix is None:
            self.sim_start_unix = float(msg["stamp"]) - t
        self.truth_log.append((t, float(msg["stamp"]), self.distance_m, self.speed_m_s))
        mode = (str(msg.get("mode")), bool(msg.get("armed")))
        if not self.modes or self.modes[-1][1:] != mode:
            self.modes.append((t, *mode))
        sending = self.status is not None and self.status.state in ("HOMING", "HOLD", "ARRIVED")
        setpoints = self.rec.setpoints_sent
        self.rec.sample(t, pos, vel, self._accel if sending else None)
        self.rec.setpoints_sent = setpoints  # counted by the companion, not per sample
        if t + 1e-9 >= self._next_frame_s:
            self._next_frame_s = t + self.frame_period_s
            truth = self.world.landmarks_m - pos
            truth /= np.linalg.norm(truth, axis=1, keepdims=True)
            fov = math.radians(self.world.camera.fov_deg)
            axis = np.asarray(msg["camera_axis"], dtype=np.float64)
            self.rec.frame(t, fov_margin_deg(truth, fov), not bool(in_cone(truth, axis, fov).all()))

    def line(self) -> str:
        s = self.status
        state = s.state if s else "starting"
        seen = ",".join(s.visible) if s else "-"
        margin = f"{s.fov_margin_deg:5.1f}" if s and s.fov_margin_deg is not None else "  -  "
        return (f"t={self.t_s:6.1f} s  {state:<9}  {self.distance_m:6.2f} m from home  "
                f"landmarks {seen:<12}  FOV margin {margin} deg")


COMPANION_START_LIMIT_S = 120.0


def _wait_for_companion(status_sub: Any, fly: subprocess.Popen[bytes], quiet: bool) -> float:
    """Block until the companion publishes its first status (or exits, or 120 s pass)."""
    t0 = time.monotonic()
    next_note = t0 + 5.0
    while status_sub.latest() is None and fly.poll() is None:
        now = time.monotonic()
        if now - t0 > COMPANION_START_LIMIT_S:
            break
        if not quiet and now >= next_note:
            next_note = now + 5.0
            print(f"homing demo: waiting for the companion to start ({now - t0:.0f} s)",
                  file=sys.stderr, flush=True)
        time.sleep(0.05)
    return time.monotonic() - t0


def run_demo(world_path: Path, out_dir: Path, *, plot: Path | None,
             log: Path | list[Path] | None,
             json_out: Path | None, world_overrides: dict[str, Any] | None = None,
             quiet: bool = False, on_tick: Hook | None = None,
             camera: str = "bearing", foxglove: str | None = None,
             security: DemoSecurity | None = None) -> dict[str, Any]:
    """Run the networked demo; return the metrics plus ``companion_exit``,
    ``companion_failure`` (:func:`companion_failure`), ``sim_start_unix``,
    ``mavlink_rejected`` and the ``watcher`` (tests read its truth log).

    ``on_tick(watcher, ports)`` is called every loop iteration (tests inject
    faults and garbage with it); ``world_overrides`` are merged into the world.
    ``camera="render"``: the simulator renders images and ``homing detect`` turns them
    into bearings (:class:`RenderChain`). ``foxglove`` (``[HOST:]PORT``): the companion
    serves the flight live there and the simulator the truth on the next port
    (:func:`live_endpoints`). ``security``: ``homing demo --secure`` (:class:`DemoSecurity`).
    """
    from companion.io.zenoh_bus import ZenohBus  # noqa: PLC0415

    world = load_world(world_path)
    out_dir.mkdir(parents=True, exist_ok=True)
    logs = [log] if isinstance(log, Path) else list(log or [out_dir / "flight.jsonl"])
    files = DemoFiles(out_dir, out_dir / "world.yaml", out_dir / "mission.yaml",
                      logs[0], plot, json_out, more_logs=logs[1:])
    mav, zen, zen_fly, truth_port, pilot_port = (
        free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_STREAM),
        free_port(socket.SOCK_STREAM), free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_DGRAM))
    ports = DemoPorts(mav, zen, zen_fly, truth_port, pilot_port)
    write_inputs(world, files, mav, zen, zen_fly, world_overrides, security,
                 "simulator" if camera == "render" else "camera")
    world = load_world(files.world)
    chain = RenderChain(world, files, zen, security) if camera == "render" else None
    truth_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    truth_sock.bind(("127.0.0.1", truth_port))
    truth_sock.setblocking(False)
    watcher = Watcher(world)
    truth_log = TruthLog(files.truth, list(world.landmark_ids), world.landmarks_m, world.home_m,
                         world.camera.fov_deg)
    tty = sys.stderr.isatty()
    with files.sim_log.open("w") as sim_err, files.fly_log.open("w") as fly_err:
        pilot = DemoPilot(pilot_port, world.file.mavlink.flavour,
                          signing_key=security.signing_key() if security is not None else None)
        # The companion first, and the simulator's clock only once the companion's loop runs
        # (its first status): the world's faults and the pilot's script are in simulated
        # time, and a loaded or slow computer can take many seconds to start a Python process.
        live = live_endpoints(foxglove)
        fly = _spawn(["fly", str(files.mission), "--log", str(files.log),
                      *(a for p in files.more_logs for a in ("--log", str(p))),
                      *(("--foxglove", live[0]) if live else ())], fly_err)
        bus = ZenohBus(ZenohConfig(
            mode="peer", listen=[], status_key=world.mission.zenoh.status_key,
            connect=[endpoint(security, zen_fly)],
            tls=security.zenoh_tls("ground") if security is not None else None),
            subscribe_bearings=False)
        status_sub = bus.subscribe(world.mission.zenoh.status_key, decode_status)
        waited_s = _wait_for_companion(status_sub, fly, quiet)
        if not quiet:
            print(f"homing demo: companion up after {waited_s:.1f} s; starting the simulator",
                  file=sys.stderr, flush=True)
        sim = _spawn(["sim", str(files.world), "--truth-out", f"udp:127.0.0.1:{truth_port}",
                      "--gcs", f"udpout:127.0.0.1:{pilot_port}",
                      *(("--foxglove", live[1]) if live else ()),
                      *(("--signing-key", str(security.key_file)) if security is not None else ()),
                      *(chain.sim_args if chain is not None else [])], sim_err)
        if chain is not None:
            chain.start()
        seq = 0
        next_print = 0.0
        done_at: float | None = None
        try:
            while True:
                select.select([truth_sock], [], [], 0.02)
                with contextlib.suppress(BlockingIOError):
                    while True:  # drain what has arrived, then look at the status
                        msg = json.loads(truth_sock.recv(65536))
                        watcher.on_truth(msg)
                        truth_log.sample(float(msg["stamp"]), msg["position"], msg["velocity"],
                                         msg["camera_axis"])
                got = status_sub.latest()
                if got is not None and got.seq != seq:
                    seq = got.seq
                    watcher.on_status(got.value)
                pilot.step(time.monotonic(), watcher.status.state if watcher.status else None)
                if on_tick is not None:
                    on_tick(watcher, ports)
                if not quiet and time.monotonic() >= next_print:
                    next_print = time.monotonic() + (0.2 if tty else 2.0)
                    print(("\r" if tty else "") + watcher.line(), end="" if tty else "\n",
                          file=sys.stderr, flush=True)
                if watcher.t_s > world.file.max_time_s or sim.poll() is not None:
                    break
                if fly.poll() is not None:
                    # Watch the hand-over a little longer (the autopilot's Hold or Land).
                    done_at = done_at if done_at is not None else watcher.t_s
                    if watcher.t_s - done_at > FINISH_GRACE_S:
                        break
        except KeyboardInterrupt:
            print("\nhoming demo: interrupted, stopping the companion and the simulator",
                  file=sys.stderr)
        finally:
            fly_stopped = fly.poll() is None
            fly_exit = _stop(fly, signal.SIGINT, 6.0)
            if chain is not None:
                chain.stop()
            _stop(sim, signal.SIGTERM, 5.0)
            bus.close()
            truth_sock.close()
            truth_log.close()
            pilot.close()
    if not quiet and tty:
        print(file=sys.stderr)
    metrics = watcher.rec.finish()
    if plot is not None:
        from sim.lockstep.plot import plot_episode  # noqa: PLC0415

        plot_episode(world, watcher.rec.trace, metrics, plot, f"{world_path.name} (demo)")
    if json_out is not None:
        json_out.write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    extra = watcher.status.extra if watcher.status is not None else {}
    return {**metrics, "companion_exit": fly_exit,
            "companion_failure": companion_failure(
                fly_exit, files.fly_log, signal.SIGINT if fly_stopped else None),
            "sim_start_unix": watcher.sim_start_unix,
            "mavlink_rejected": extra.get("mavlink_rejected"),
            "mavlink_bytes_discarded": extra.get("mavlink_bytes_discarded"), "watcher": watcher}


def live_endpoints(foxglove: str | None) -> tuple[str, str] | None:
    """``homing demo --foxglove [HOST:]PORT``: the companion's live view on HOST:PORT, the
    simulator's truth on HOST:PORT+1 (ConfigError for port 0 or 65535: no next port)."""
    if foxglove is None:
        return None
    from companion.errors import ConfigError  # noqa: PLC0415
    from companion.logs.live import parse_endpoint  # noqa: PLC0415

    host, port = parse_endpoint(foxglove)
    if not 0 < port < 65535:
        raise ConfigError(f"--foxglove {foxglove}: the demo needs PORT and PORT+1 (1-65534)")
    h = f"[{host}]" if ":" in host else host
    return f"{h}:{port}", f"{h}:{port + 1}"


class RenderChain:
    """``homing demo --camera render``: pixels -> ``homing detect`` -> bearings -> ``homing fly``.

    The simulator renders frames (``--camera render``) and serves a second MAVLink
    endpoint (``--gcs``) on which ``homing detect`` reads the gimbal attitude; the
    detector subscribes to the images on the simulator's Zenoh port and listens on its own
    port, which the companion's mission is rewritten to connect to for the bearings.
    Files: ``camera.yaml`` (the detector's camera file: the renderer's intrinsics) and
    ``detect.stderr.txt`` in the demo folder.
    """

    def __init__(self, world: World, files: DemoFiles, sim_zenoh_port: int,
                 security: DemoSecurity | None = None) -> None:
        from sim.camera.image_node import camera_file_for, render_config  # noqa: PLC0415

        self.attitude_port = free_port(socket.SOCK_DGRAM)
        self.detect_zenoh_port = free_port(socket.SOCK_STREAM)
        self.camera_file = files.out_dir / "camera.yaml"
        self.log_path = files.out_dir / "detect.stderr.txt"
        key = render_config(world).image_key
        cam = camera_file_for(
            world, source=f"zenoh:{key}", mavlink_url=f"udpin:127.0.0.1:{self.attitude_port}",
            zenoh={"mode": "peer", "connect": [endpoint(security, sim_zenoh_port)],
                   "listen": [endpoint(security, self.detect_zenoh_port)],
                   "bearings_key": world.mission.zenoh.bearings_key,
                   **({"tls": security.node("camera")} if security is not None else {})})
        if security is not None:
            cam["attitude"]["signing_key_file"] = str(security.key_file)
        self.camera_file.write_text(yaml.safe_dump(cam, sort_keys=False), encoding="utf-8")
        mission = yaml.safe_load(files.mission.read_text(encoding="utf-8"))
        mission["zenoh"]["connect"] = [endpoint(security, self.detect_zenoh_port)]
        files.mission.write_text(yaml.safe_dump(mission, sort_keys=False), encoding="utf-8")
        self.sim_args = ["--camera", "render", "--gcs", f"udpout:127.0.0.1:{self.attitude_port}"]
        self.proc: subprocess.Popen[bytes] | None = None
        self._log: IO[str] | None = None
        self.exit_code: int | None = None

    def start(self) -> None:
        """Start ``homing detect`` on the camera file."""
        self._log = self.log_path.open("w")
        self.proc = _spawn(["detect", str(self.camera_file)], self._log)

    def stop(self) -> None:
        """Stop the detector (SIGINT: it prints its counters) and close its log."""
        if self.proc is not None:
            self.exit_code = _stop(self.proc, signal.SIGINT, 5.0)
        if self._log is not None:
            self._log.close()
