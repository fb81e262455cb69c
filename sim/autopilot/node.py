"""``homing sim``: the mock autopilot in real time (or N times faster) on real endpoints.

Usage::

    python -m sim.autopilot.node WORLD.yaml [--gcs URL]... [--speedup N] [--physics-hz HZ]
                           [--signing-key FILE] [--duration S] [--truth-out udp:127.0.0.1:PORT]
                           [--truth-hz HZ] [--tlog FILE.tlog] [--foxglove [HOST:]PORT]

- The companion's endpoint is the world's ``mavlink.url`` (default
  ``udpout:127.0.0.1:14550``); each ``--gcs URL`` adds one more endpoint
  served beside it, as ArduPilot SITL serves several ports. Each endpoint is
  its own MAVLink channel (sequence numbers, message intervals, acks).
- Physics runs at ``--physics-hz`` (200) on simulated time; the loop sleeps so
  that simulated time runs ``--speedup`` times as fast as the wall clock.
- Plugins: :func:`run` calls every plugin with the :class:`sim.lockstep.truth.SimTruth`
  of every physics step (the camera node is one). A plugin that raises stops
  the simulator (the error is not hidden).
- Truth output (optional, for demos and tests): ``--truth-out udp:HOST:PORT``
  (HOST must be loopback) sends one UTF-8 JSON datagram per ``1 / --truth-hz``
  seconds of simulated time, from a socket bound on 127.0.0.1::

      {"t": 1.25, "stamp": 1765540001.25, "position": [n, e, d], "velocity": [vn, ve, vd],
       "camera_axis": [x, y, z], "mode": "GUIDED", "armed": true}

- The Zenoh camera simulator (:class:`sim.camera.node.CameraNode`) runs as
  a plugin unless ``--no-camera``: it follows the true position and the
  gimbal model's camera axis and publishes bearings on the world's zenoh
  endpoints (``--camera-frame ned|camera``).
- ``--tlog FILE.tlog``: every MAVLink frame the mock sends and receives on the companion's
  endpoint, in the telemetry-log format ``homing fly --tlog`` writes
  (:mod:`companion.logs.tlog`); the counts are printed at the end.
- ``--foxglove [HOST:]PORT``: the truth served live over the Foxglove WebSocket protocol
  (:mod:`sim.autopilot.recording`), loopback unless a HOST is named.
- ``--signing-key FILE`` (32 bytes): MAVLink 2 signing on every endpoint.
- ``--duration S``: stop after S seconds of simulated time (default: the
  world's ``max_time_s`` plus a minute; a signal stops it earlier).
- SIGINT / SIGTERM stop the loop cleanly (exit status 0); a bad world file or
  flag exits 2 with one line on stderr.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np

from companion.argtypes import positive_float
from companion.endpoints import is_loopback
from companion.errors import ConfigError
from companion.extras import MissingExtra
from companion.io.mavlink_link import load_signing_key
from companion.io.mavlink_transport import Transport, open_transport
from companion.logs.live import add_flag, parse_endpoint
from companion.logs.tlog import open_tlog_transport
from sim.autopilot.mock import MockAutopilot
from sim.autopilot.recording import LiveTruth, report_tlog
from sim.lockstep.truth import SimTruth
from sim.lockstep.world import World, build_world

Plugin = Callable[[SimTruth], None]
MAX_LAG_S = 0.5


class TruthStream:
    """Plugin: truth as JSON datagrams to a loopback UDP port at ``rate_hz`` of simulated time."""

    def __init__(self, url: str, rate_hz: float, autopilot: MockAutopilot) -> None:
        scheme, _, rest = url.partition(":")
        host, _, port = rest.rpartition(":")
        if scheme != "udp" or not port.isdigit() or not is_loopback(host or "x"):
            raise ConfigError(f"--truth-out {url}: expected udp:127.0.0.1:PORT (loopback only)")
        self.addr = ("127.0.0.1", int(port))
        self.period_s = 1.0 / rate_hz
        self._next_s = 0.0
        self._ap = autopilot
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)

    def __call__(self, truth: SimTruth) -> None:
        if truth.t_s + 1e-9 < self._next_s:
            return
        self._next_s = truth.t_s + self.period_s
        payload = {
            "t": round(truth.t_s, 4), "stamp": truth.stamp_s,
            "position": [float(x) for x in truth.position_m],
            "velocity": [float(x) for x in truth.velocity_m_s],
            "camera_axis": [float(x) for x in truth.camera_axis_ned],
            "mode": self._ap.mode, "armed": self._ap.armed,
        }
        with contextlib.suppress(OSError):  # nobody listening: a truth stream is best effort
            self.sock.sendto(json.dumps(payload).encode("utf-8"), self.addr)

    def close(self) -> None:
        self.sock.close()


def run(
    world: World,
    gcs_urls: Sequence[str] = (),
    speedup: float = 1.0,
    plugins: Sequence[Plugin] = (),
    stop: threading.Event | None = None,
    *,
    physics_hz: float = 200.0,
    signing_key: bytes | None = None,
    duration_s: float | None = None,
    truth_out: str | None = None,
    truth_hz: float = 50.0,
    on_start: Callable[[MockAutopilot], None] | None = None,
    tlog: Path | None = None,
) -> MockAutopilot:
    """Run the mock autopilot until ``stop`` is set or ``duration_s`` of simulated time pass.

    Parameters
    ----------
    world
        The world (its ``mavlink.url`` is the companion's endpoint).
    gcs_urls
        Extra endpoints (ground stations), pymavlink URL grammar.
    speedup
        Simulated seconds per wall-clock second.
    plugins
        Called with the truth after every physics step, in order.
    stop
        Set it (from another thread or a signal handler) to end the loop.
    physics_hz, signing_key, duration_s, truth_out, truth_hz
        See the module docstring.
    on_start
        Called once with the autopilot before the first step (tests, wiring).
    tlog
        Record the companion's endpoint (the first) to this tlog (``--tlog``).

    Returns
    -------
    MockAutopilot
        The autopilot at the end (counters, final state).
    """
    if speedup <= 0 or physics_hz <= 0:
        raise ConfigError("--speedup and --physics-hz must be positive")
    stop = stop if stop is not None else threading.Event()
    transports: list[Transport] = []
    truth_stream: TruthStream | None = None
    try:
        for url in (world.file.mavlink.url, *gcs_urls):
            recorded = open_tlog_transport(url, tlog) if not transports else None
            transports.append(recorded or open_transport(url))
        ap = MockAutopilot(world, links=len(transports), start_unix_s=time.time(),
                           signing_key=signing_key,
                           rng=np.random.default_rng(world.file.seed))
        all_plugins = list(plugins)
        if truth_out is not None:
            truth_stream = TruthStream(truth_out, truth_hz, ap)
            all_plugins.append(truth_stream)
        if on_start is not None:
            on_start(ap)
        _loop(ap, transports, all_plugins, stop=stop, dt_s=1.0 / physics_hz, speedup=speedup,
              duration_s=duration_s)
        return ap
    finally:
        if tlog is not None and transports:
            report_tlog(tlog, transports[0])
        for tr in transports:
            tr.close()
        if truth_stream is not None:
            truth_stream.close()


def _loop(ap: MockAutopilot, transports: list[Transport], plugins: list[Plugin], *,
          stop: threading.Event, dt_s: float, speedup: float, duration_s: float | None) -> None:
    wall0 = time.monotonic()
    steps = 0
    while not stop.is_set():
        now = time.monotonic()
        for idx, tr in enumerate(transports):
            for data in tr.recv(now):
                ap.receive(idx, data, frame_boundary=tr.datagram)
        ap.step(dt_s)
        steps += 1
        for idx, frames in enumerate(ap.drain()):
            for frame in frames:
                transports[idx].send(frame, now)
        truth = ap.truth()
        for plugin in plugins:
            plugin(truth)
        if duration_s is not None and ap.t_s >= duration_s:
            break
        due = wall0 + steps * dt_s / speedup
        lag = due - time.monotonic()
        if lag > 0:
            time.sleep(lag)
        elif lag < -MAX_LAG_S:
            # Fell far behind (suspended, overloaded): do not burst to catch up, and keep
            # the truth stamps on the wall clock (at speedup 1) by moving t = 0 later.
            wall0 -= lag
            ap.start_unix_s -= lag / speedup


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="homing sim",
                                description="Mock autopilot (ArduCopter-like or PX4-like) on "
                                            "the world's MAVLink endpoint, real time or faster.")
    p.add_argument("world", type=Path, help="world YAML file")
    p.add_argument("--gcs", action="append", default=[], metavar="URL",
                   help="extra MAVLink endpoint for a ground station, e.g. "
                        "udpout:127.0.0.1:14551 (repeatable)")
    p.add_argument("--speedup", type=positive_float, default=1.0,
                   help="simulated s per wall s (1)")
    p.add_argument("--physics-hz", type=positive_float, default=200.0, help="physics rate (200)")
    p.add_argument("--signing-key", type=Path, default=None, metavar="FILE",
                   help="MAVLink 2 signing key file (32 bytes)")
    p.add_argument("--duration", type=positive_float, default=None, metavar="S",
                   help="stop after S simulated seconds (default: max_time_s + 60)")
    p.add_argument("--truth-out", default=None, metavar="udp:127.0.0.1:PORT",
                   help="send truth as JSON datagrams to this loopback port")
    p.add_argument("--truth-hz", type=positive_float, default=50.0,
                   help="truth stream rate (50)")
    p.add_argument("--tlog", type=Path, metavar="FILE.tlog", default=None,
                   help="record every MAVLink frame sent and received on the companion's "
                   "endpoint (the telemetry-log format of homing fly --tlog)")
    add_flag(p, "the truth (vehicle pose, landmarks, true cone margin)")
    p.add_argument("--set", dest="sets", metavar="KEY=VALUE", action="append", default=[],
                   help="set one world key, a dotted path, to a YAML value (repeatable; e.g. "
                   "camera.noise_deg=1); checked as the file's own values")
    p.add_argument("--no-camera", action="store_true",
                   help="do not run the Zenoh camera simulator (MAVLink only)")
    p.add_argument("--camera", choices=["bearing", "render"], default="bearing",
                   help="bearing: the bearing-level camera (default, fast); render: draw the "
                        "markers and publish images on camera.render.image_key, for homing "
                        "detect (sim/camera/image_node.py)")
    p.add_argument("--camera-frame", choices=["ned", "camera"], default="ned",
                   help="publish bearings level and north-aligned (ned, default) or in the "
                        "optical frame with q_ned_camera (camera)")
    return p.parse_args(argv)


def _load(path: Path, sets: list[str]) -> World:
    """The world file (a shipped one by its name), checked to be one, with ``--set``."""
    from companion.filekind import read_expecting  # noqa: PLC0415
    from companion.overrides import parse_set, validated  # noqa: PLC0415
    from companion.resources import resolve_config  # noqa: PLC0415

    path = resolve_config(path)
    raw = read_expecting(path, "sim", "world")
    return validated(lambda r: build_world(r, str(path), path.resolve().parent), raw, str(path),
                     [parse_set(text) for text in sets])


def main(argv: list[str]) -> int:
    """Entry point of ``homing sim``; returns the exit status."""
    args = parse_args(argv)
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    try:
        world = _load(args.world, args.sets)
        key = load_signing_key(args.signing_key) if args.signing_key else None
        if args.foxglove is not None:
            parse_endpoint(args.foxglove)  # bad input before anything starts
        duration = args.duration if args.duration is not None else world.file.max_time_s + 60.0
        previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            print(f"homing sim: {world.file.mavlink.flavour} on {world.file.mavlink.url}"
                  + "".join(f", gcs {u}" for u in args.gcs), file=sys.stderr, flush=True)
            plugins: list[Plugin] = []
            live = LiveTruth.serve(world, args.foxglove) if args.foxglove else None
            if live is not None:
                print(f"homing sim: truth live on {live.url}", file=sys.stderr, flush=True)
                plugins.append(live)
            camera: Any = None
            on_start = None
            if not args.no_camera and args.camera == "render":
                from sim.camera.image_node import ImageCameraNode  # noqa: PLC0415 (OpenCV)

                camera = ImageCameraNode(world, np.random.default_rng(world.file.seed + 1))
                plugins.append(camera)
                on_start = camera.attach
            elif not args.no_camera:
                from sim.camera.node import CameraNode  # noqa: PLC0415 (needs zenoh)

                camera = CameraNode(world, np.random.default_rng(world.file.seed + 1),
                                    frame_kind=args.camera_frame)
                plugins.append(camera)
            try:
                ap = run(world, args.gcs, args.speedup, plugins, stop, physics_hz=args.physics_hz,
                         signing_key=key, duration_s=duration, truth_out=args.truth_out,
                         truth_hz=args.truth_hz, on_start=on_start, tlog=args.tlog)
            finally:
                if camera is not None:
                    camera.close()
                if live is not None:
                    live.close()
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
    except MissingExtra as exc:
        print(f"homing sim: {exc}", file=sys.stderr)
        return 2
    except (ConfigError, ConnectionError) as exc:
        # ConnectionError: the camera's Zenoh session could not open (e.g. port in use).
        print(f"homing sim: {exc}", file=sys.stderr)
        return 2
    dropped = sum(ep.codec.stats.rejected + ep.codec.stats.not_for_us for ep in ap.links)
    print(f"homing sim: stopped at t={ap.t_s:.1f} s; setpoints taken "
          f"{ap.counters.setpoints_taken}, dropped frames {dropped}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
