"""Fly ``homing fly`` against a real autopilot's SITL and measure it (issue 10, part 4).

Run (from the repository, with its ``.venv``)::

    .venv/bin/python bench/sitl_flight.py --autopilot ardupilot --launch --json out.json
    .venv/bin/python bench/sitl_flight.py --autopilot px4 --launch --plot px4.png
    .venv/bin/python bench/sitl_flight.py --autopilot ardupilot --connect \\
        --set control.damping=1.0 --noise-deg 0.5

Not part of ``make test``: a run takes 3-6 minutes of wall time and needs the
SITL builds of ``docs/sitl.md`` (outside the repository). Nothing is asserted;
the figures are printed, written with ``--json`` and drawn with ``--plot``.

What one run does, every socket on 127.0.0.1 (CONTRACT section 9):

1. SITL. ``--launch`` starts the autopilot's own simulator with its launcher
   (``--ardupilot-launcher``, ``--px4-launcher``) in a fresh run directory and
   kills it at the end, also on Ctrl-C, SIGTERM and errors; ``--connect`` uses
   one the user started and leaves it running, in a hold mode.
2. Pilot: plain pymavlink on the GCS link (``--gcs-url``), acting as a ground
   station would. ArduCopter (``tcp:127.0.0.1:5760``, serial0, which the
   simulator waits for): heartbeat, GPS fix and EKF position, GUIDED re-sent
   until HEARTBEAT says custom_mode 4 (the firmware resets to STABILIZE about
   2.5 s after the first connection), arming retried until the EKF uses GPS
   (about 42 s), NAV_TAKEOFF to the start height, a GUIDED position setpoint
   to the start, then a wait until the vehicle is still there; ``homing fly``
   then takes over in GUIDED. PX4 (``udpin:127.0.0.1:14550``): arming retried,
   NAV_TAKEOFF, OFFBOARD position setpoints streamed by the pilot to the
   start, Hold (AUTO_LOITER) and a wait until still; ``homing fly`` starts
   (it streams stop setpoints while it waits), and after 1.5 s of that stream
   the pilot selects OFFBOARD, as a user would. Every mode change is recorded.
   The setpoints to the start are the true start plus the offset of the
   autopilot's local frame from the truth, refreshed every second. PX4's UDP
   links are connect()ed to PX4's own source ports (``--gcs-peer``,
   ``--truth-peer``), so another program sending to the well-known port
   (a mock autopilot's default ``udpout:127.0.0.1:14550``) is not read as a
   second system 1 and gets none of the pilot's commands; the PX4 streams the
   pilot does not read (~400 messages/s) are switched off.
   ArduCopter's RC throttle input defaults to 1000 without a transmitter
   (``AP_RCProtocol_UDP.cpp`` ``set_default_pwm_input_values``), so LOITER
   after the hand-over would descend; with ``--rc-centre`` (default) the pilot
   sends RC_CHANNELS_OVERRIDE with centred sticks once airborne, as a pilot's
   transmitter at rest would.
3. Truth. ArduCopter SITL: SIM_STATE (id 108) asked for with
   MAV_CMD_SET_MESSAGE_INTERVAL on the GCS link (``GCS_Common.cpp``
   ``MSG_SIM_STATE`` -> ``SITL.cpp`` ``SIM::sim_state_send``: the simulator's
   own state, lat_int/lon_int in degE7, alt AMSL in m, vn/ve/vd in m/s; it is
   in no stream by default). ``SIM_Aircraft.cpp`` ``update_position`` turns
   the simulated metres into a location with ``Location::offset`` (a flat
   earth scaled by ``LATLON_TO_M``), so the truth is converted back with the
   inverse, ``Location::get_distance_NED``; it is quantised to 1e-7 deg (1.1
   cm) and 1 cm of height. PX4 SIH: HIL_STATE_QUATERNION on the SIH display
   link (``udpin:127.0.0.1:19410``; ``px4-rc.mavlink`` streams it at 25 Hz,
   ``HIL_STATE_QUATERNION.hpp`` fills it from the ``*_groundtruth`` topics that
   ``sih.cpp`` publishes), asked for at ``--truth-hz``; SIH integrates in WGS-84
   ECEF, so the truth goes through geodetic -> ECEF -> NED. The origin is the
   true position on the ground just after arming (the takeoff point): the
   landmarks' NED metres are relative to it, z = 0 is the ground there.
4. Bearings: at ``--rate-hz`` from the truth (extrapolated with the true
   velocity to the capture instant), through the project's camera model
   (``sim.camera.bearing_camera.Camera``: cone, ``--noise-deg``, ``--dropout``,
   seeded by ``--seed``), stamped with the capture time and published
   ``--latency-ms`` later on Zenoh exactly as CONTRACT section 5 (the codec's
   ``encode_bearings``, frame ``ned``). SITL has no gimbal, so the camera is an
   ideal one aimed at the mean TRUE bearing (the companion's gimbal commands
   are refused with MAV_RESULT_FAILED and change nothing). The Zenoh session
   listens on a free loopback TCP port, multicast scouting off; the mission
   connects to it, and the status the companion publishes comes back on it.
5. The companion: a mission written to the output folder (home bearings from
   the truth at home, ``fov_deg`` from the camera, the mission defaults or
   ``--mission`` otherwise, ``mavlink.url`` the companion link, ``mavlink.autopilot``
   the flavour), ``--set KEY=VALUE`` overrides for any key, validated before
   anything starts; ``python -m companion.cli fly MISSION --log flight.jsonl``
   from this interpreter, stderr to ``fly.stderr.txt``.
6. Measures, from the truth: the CONTRACT section 8 metrics (as ``homing demo``
   computes them, ``sim.lockstep.metrics.EpisodeRecorder``; time 0 is when the
   companion first reports HOMING), the time to rest within 0.3 m and 0.5 m
   (within the radius at truth speed < 0.2 m/s for 1 s), the declaration and
   its error, the hand-over (the first mode the autopilot reached after
   ARRIVED, and when), the reported-velocity bias while the vehicle was truly
   still (LOCAL_POSITION_NED velocity minus the truth interpolated to its
   receive time, averaged over the stretches of >= 1 s where the true speed
   stayed under 0.1 m/s), the companion's exit status and whether its stderr
   holds a traceback, and the last seconds of HOMING from its flight log.
   ``--max-time-s`` bounds the homing phase. Also the pauses of the truth
   stream (a loaded machine starves the SITL: up to 1 s at load averages of
   6-10 on 2 cores, and every pause sends the companion to HOLD), why the
   companion left HOMING, the load average and this script's CPU; a run with
   pauses is flagged, ``--renice N`` gives the processes a nice value.

Exit status: 0 when the companion declared arrival within the arrival radius,
the autopilot reached the hand-over mode and the companion exited 0 without a
traceback; 1 when the flight ran but one of those failed (the summary says
which); 2 for bad options, scenario or mission; 3 when the SITL or the set-up
failed (each step has a time-out and says what it waited for); 130 on Ctrl-C.
With ``--json`` the figures (or the error and the phase it happened in) are
written in every case.
"""

from __future__ import annotations

import argparse
import contextlib
import gzip
import json
import logging
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec
import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from companion.config import ZenohConfig, build_mission  # noqa: E402
from companion.core.control import gimbal_axis  # noqa: E402
from companion.core.measurement import in_cone  # noqa: E402
from companion.errors import ConfigError  # noqa: E402
from companion.protocol.bearing_codec import (  # noqa: E402
    StatusMessage,
    decode_status,
    encode_bearings,
)
from companion.protocol.mavlink_events import (  # noqa: E402
    custom_mode_for,
    intent_mode,
    mode_name_for,
)
from sim.camera.bearing_camera import Camera, CameraParams  # noqa: E402
from sim.demo import companion_failure, free_port  # noqa: E402
from sim.lockstep.metrics import EpisodeRecorder, fov_margin_deg  # noqa: E402
from sim.lockstep.world import DEFAULT_MISSION, World, build_world  # noqa: E402

log = logging.getLogger("sitl_flight")

SITL_DIR = Path("/work/sitl")

# The runs: 4 landmarks on the ground at the corners of a 12 m square, home 12 m
# above its centre, start 11.5 m from home (4 m higher). NED metres about the takeoff point.
DEFAULT_LANDMARKS = {"NE": [6.0, 6.0, 0.0], "SE": [-6.0, 6.0, 0.0], "SW": [-6.0, -6.0, 0.0],
                     "NW": [6.0, -6.0, 0.0]}
DEFAULT_HOME = [0.0, 0.0, -12.0]
DEFAULT_START = [9.0, -6.0, -16.0]

FLAVOURS = {
    "ardupilot": {"gcs": "tcp:127.0.0.1:5760", "companion": "tcp:127.0.0.1:5762",
                  "launcher": SITL_DIR / "run_arducopter.sh", "pidfile": "arducopter.pid",
                  "name": "ArduCopter SITL"},
    "px4": {"gcs": "udpin:127.0.0.1:14550", "companion": "udpin:127.0.0.1:14540",
            "truth": "udpin:127.0.0.1:19410", "launcher": SITL_DIR / "run_px4.sh",
            "pidfile": "px4.pid", "name": "PX4 SITL (SIH)"},
}

# MAVLink numbers used here (common.xml).
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MAV_RESULT_ACCEPTED = 0
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_AUTOPILOT_INVALID = 8
MAV_FRAME_LOCAL_NED = 1
POSITION_ONLY_MASK = 3576
"""SET_POSITION_TARGET_LOCAL_NED type_mask: position used; velocity, acceleration, yaw, yaw rate ignored."""
MSG_ID = {"SIM_STATE": 108, "HIL_STATE_QUATERNION": 115, "LOCAL_POSITION_NED": 32,
          "GLOBAL_POSITION_INT": 33, "GPS_RAW_INT": 24, "EKF_STATUS_REPORT": 193,
          "EXTENDED_SYS_STATE": 245, "HOME_POSITION": 242, "SYS_STATUS": 1, "ATTITUDE": 30,
          "ATTITUDE_QUATERNION": 31, "ATTITUDE_TARGET": 83, "POSITION_TARGET_LOCAL_NED": 85,
          "SERVO_OUTPUT_RAW": 36, "HIL_ACTUATOR_CONTROLS": 93}
EKF_POS_HORIZ_ABS = 16
EKF_CONST_POS_MODE = 128
RC_IGNORE = 65535

LATLON_TO_M = 0.011131884502145034
"""ArduPilot ``AP_Math/definitions.h``: metres per 1e-7 degree of latitude (flat earth)."""
WGS84_A = 6378137.0
WGS84_E2 = 6.69437999014e-3

STILL_TRUE_SPEED_M_S = 0.1
STILL_MIN_S = 1.0
REST_SPEED_M_S = 0.2
REST_HOLD_S = 1.0
PX4_OFFBOARD_STREAM_S = 1.5
"""PX4 SITL accepted OFFBOARD and held it after a 1.5 s setpoint stream (/work/shared/sitl/px4.md)."""


class SetupError(RuntimeError):
    """A step before the homing phase did not complete (time-out, refusal, dead SITL)."""



class Projection:
    """Geodetic truth (degE7, degE7, m) -> NED metres about an origin, for one simulator.

    ``ardupilot``: the inverse of ``SIM_Aircraft::update_position`` (``Location::offset``),
    i.e. ``Location::get_distance_NED``: north = dlat * LATLON_TO_M, east = dlon *
    LATLON_TO_M * cos(mean latitude). ``px4``: WGS-84 geodetic -> ECEF -> NED, the frame
    SIH integrates in (``sih.cpp`` ``_p_E``, ``LatLonAlt::toEcef``).
    """

    def __init__(self, kind: str, lat_e7: float, lon_e7: float, alt_m: float) -> None:
        self.kind = kind
        self.lat_e7, self.lon_e7, self.alt_m = float(lat_e7), float(lon_e7), float(alt_m)
        lat, lon = math.radians(self.lat_e7 * 1e-7), math.radians(self.lon_e7 * 1e-7)
        self._ecef0 = _ecef(np.array([lat]), np.array([lon]), np.array([self.alt_m]))[0]
        sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
        self._r_ned_ecef = np.array([[-sl * co, -sl * so, cl], [-so, co, 0.0],
                                     [-cl * co, -cl * so, -sl]])

    def to_ned(self, lat_e7: np.ndarray, lon_e7: np.ndarray, alt_m: np.ndarray) -> np.ndarray:
        """Rows of NED metres for arrays of degE7 latitude, longitude and AMSL metres."""
        lat_e7 = np.asarray(lat_e7, dtype=np.float64)
        lon_e7 = np.asarray(lon_e7, dtype=np.float64)
        alt_m = np.asarray(alt_m, dtype=np.float64)
        if self.kind == "ardupilot":
            dlon = (lon_e7 - self.lon_e7 + 1.8e9) % 3.6e9 - 1.8e9
            scale = np.maximum(np.cos(np.radians((lat_e7 + self.lat_e7) * 0.5e-7)), 0.01)
            return np.column_stack([(lat_e7 - self.lat_e7) * LATLON_TO_M,
                                    dlon * LATLON_TO_M * scale, self.alt_m - alt_m])
        ecef = _ecef(np.radians(lat_e7 * 1e-7), np.radians(lon_e7 * 1e-7), alt_m)
        out: np.ndarray = (ecef - self._ecef0) @ self._r_ned_ecef.T
        return out

    def describe(self) -> dict[str, Any]:
        return {"kind": self.kind, "lat_deg": self.lat_e7 * 1e-7, "lon_deg": self.lon_e7 * 1e-7,
                "alt_amsl_m": round(self.alt_m, 3)}


def _ecef(lat: np.ndarray, lon: np.ndarray, h: np.ndarray) -> np.ndarray:
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * np.sin(lat) ** 2)
    return np.column_stack([(n + h) * np.cos(lat) * np.cos(lon), (n + h) * np.cos(lat) * np.sin(lon),
                            (n * (1.0 - WGS84_E2) + h) * np.sin(lat)])


@dataclass
class TruthNow:
    t_s: float
    position_m: np.ndarray
    velocity_m_s: np.ndarray


class TruthStore:
    """Every truth sample (receive time, degE7, degE7, m AMSL, NED m/s), thread-safe."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._lock = threading.Lock()
        self._t: list[float] = []
        self._geo: list[tuple[int, int, float]] = []
        self._vel: list[tuple[float, float, float]] = []
        self.projection: Projection | None = None

    def add(self, t_s: float, lat_e7: int, lon_e7: int, alt_m: float,
            vel: tuple[float, float, float]) -> None:
        with self._lock:
            self._t.append(t_s)
            self._geo.append((lat_e7, lon_e7, alt_m))
            self._vel.append(vel)

    @property
    def count(self) -> int:
        with self._lock:
            return len(self._t)

    def latest_geo(self) -> tuple[float, tuple[int, int, float], tuple[float, float, float]] | None:
        with self._lock:
            if not self._t:
                return None
            return self._t[-1], self._geo[-1], self._vel[-1]

    def set_origin_here(self, samples: int = 10) -> Projection:
        """The origin: the mean of the last ``samples`` positions (the vehicle is on the ground)."""
        with self._lock:
            geo = np.asarray(self._geo[-samples:], dtype=np.float64)
        if len(geo) == 0:
            raise SetupError("no truth sample to take the origin from")
        self.projection = Projection(self.kind, *geo.mean(axis=0))
        return self.projection

    def latest(self) -> TruthNow | None:
        """The newest sample in NED (None before the origin is set or the first sample)."""
        got = self.latest_geo()
        if got is None or self.projection is None:
            return None
        t, (lat, lon, alt), vel = got
        pos = self.projection.to_ned(np.array([lat]), np.array([lon]), np.array([alt]))[0]
        return TruthNow(t, pos, np.asarray(vel, dtype=np.float64))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, positions NED, velocities NED) of every sample so far."""
        with self._lock:
            t = np.asarray(self._t, dtype=np.float64)
            geo = np.asarray(self._geo, dtype=np.float64).reshape(-1, 3)
            vel = np.asarray(self._vel, dtype=np.float64).reshape(-1, 3)
        if self.projection is None:
            raise SetupError("the truth origin was never set")
        return t, self.projection.to_ned(geo[:, 0], geo[:, 1], geo[:, 2]), vel


def interp_rows(t_query: np.ndarray, t: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Linear interpolation of each column of ``rows`` (sampled at ``t``) at ``t_query``."""
    return np.column_stack([np.interp(t_query, t, rows[:, k]) for k in range(rows.shape[1])])



def _connect(url: str, source_component: int, timeout_s: float,
             peer: tuple[str, int] | None = None) -> Any:
    """A pymavlink connection, retried while a TCP port is not listening yet.

    ``peer``: for a ``udpin:`` URL, the only sender to accept. The socket is connect()ed to it,
    so the kernel drops datagrams from anybody else. Without that, any program sending to the
    well-known port (a mock autopilot's default ``udpout:127.0.0.1:14550``) is read as a second
    system 1, and pymavlink's udpin writes every command to every sender it has heard.
    """
    from pymavlink import mavutil  # noqa: PLC0415

    deadline = time.monotonic() + timeout_s
    last: Exception | None = None
    while time.monotonic() < deadline:
        try:
            conn = mavutil.mavlink_connection(url, source_system=255,
                                              source_component=source_component,
                                              autoreconnect=False)
        except OSError as exc:
            last = exc
            time.sleep(0.2)
            continue
        if peer is not None and url.startswith("udpin:"):
            conn.port.connect(peer)
            conn.clients = {peer}
            conn.clients_last_alive = {peer: time.time()}
        return conn
    raise SetupError(f"cannot open {url} within {timeout_s:.0f} s: {last}")


def parse_peer(text: str) -> tuple[str, int] | None:
    """``127.0.0.1:PORT`` -> (host, port); empty -> None (accept any sender)."""
    if not text:
        return None
    host, _, port = text.rpartition(":")
    if host != "127.0.0.1" or not port.isdigit():
        raise argparse.ArgumentTypeError(f"expected 127.0.0.1:PORT, got {text!r}")
    return host, int(port)


@dataclass
class LinkState:
    mode: str | None = None
    custom_mode: int | None = None
    armed: bool = False
    heartbeat_s: float = -math.inf
    gps_fix: int = 0
    ekf_flags: int = 0
    relative_alt_m: float | None = None
    amsl_alt_m: float | None = None
    landed_state: int | None = None
    home: tuple[int, int, float] | None = None


class AutopilotLink:
    """The pilot's GCS link: a reader thread keeps the state and every sample; sends are locked.

    Parameters
    ----------
    url
        pymavlink URL of the GCS link (loopback).
    flavour
        ``ardupilot`` or ``px4`` (mode names come from the project's codec tables).
    truth
        ArduCopter: the store SIM_STATE goes to (the truth shares the GCS link).
    """

    def __init__(self, url: str, flavour: str, truth: TruthStore | None, connect_timeout_s: float,
                 peer: tuple[str, int] | None = None) -> None:
        self.url = url
        self.flavour = flavour
        self.truth = truth
        self.conn = _connect(url, 190, connect_timeout_s, peer)
        self.state = LinkState()
        self.modes: list[tuple[float, str, bool]] = []
        """(UNIX s, mode name, armed) at every change seen in the autopilot's HEARTBEAT."""
        self.lpn: list[tuple[float, float, float, float, float, float, float]] = []
        """(receive UNIX s, x, y, z, vx, vy, vz) of every LOCAL_POSITION_NED."""
        self.statustexts: deque[tuple[float, str]] = deque(maxlen=200)
        self.counts: dict[str, int] = {}
        self._acks: list[tuple[float, int, int]] = []
        self._text_chunks = ""
        self._lock = threading.Lock()
        self._send_lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="gcs-link", daemon=True)
        self._thread.start()

    # -- receiving
    def _run(self) -> None:
        next_heartbeat = 0.0
        while not self._stop.is_set():
            if time.monotonic() >= next_heartbeat:
                # A ground station's HEARTBEAT at 1 Hz (MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID).
                next_heartbeat = time.monotonic() + 1.0
                with contextlib.suppress(OSError):
                    self.send(lambda mav: mav.heartbeat_send(6, MAV_AUTOPILOT_INVALID, 0, 0, 0))
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.2)
            except (OSError, ValueError) as exc:
                if not self._stop.is_set():
                    log.warning("GCS link read failed: %s", exc)
                time.sleep(0.2)
                continue
            if msg is None:
                continue
            self._on_message(msg, time.time())

    def _on_message(self, msg: Any, now: float) -> None:
        kind = msg.get_type()
        with self._lock:
            self.counts[kind] = self.counts.get(kind, 0) + 1
        if kind == "BAD_DATA":
            return
        src_comp = msg.get_srcComponent()
        if kind == "HEARTBEAT":
            if msg.get_srcSystem() != 1 or src_comp != 1 or msg.autopilot == MAV_AUTOPILOT_INVALID:
                return  # the companion's heartbeat, routed by ArduPilot between its ports
            name = mode_name_for(self.flavour, int(msg.custom_mode))  # type: ignore[arg-type]
            armed = bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
            with self._cond:
                st = self.state
                if name != st.mode or armed != st.armed:
                    self.modes.append((now, name, armed))
                    log.info("autopilot: %s%s", name, ", armed" if armed else ", disarmed")
                st.mode, st.custom_mode, st.armed, st.heartbeat_s = name, int(msg.custom_mode), armed, now
                self._cond.notify_all()
        elif kind == "LOCAL_POSITION_NED":
            with self._lock:
                self.lpn.append((now, msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz))
        elif kind == "SIM_STATE" and self.truth is not None:
            self.truth.add(now, int(msg.lat_int), int(msg.lon_int), float(msg.alt),
                           (float(msg.vn), float(msg.ve), float(msg.vd)))
        elif kind == "COMMAND_ACK":
            with self._cond:
                self._acks.append((now, int(msg.command), int(msg.result)))
                self._cond.notify_all()
        elif kind == "STATUSTEXT":
            # MAVLink 2 splits a long text into 50-character chunks sharing a non-zero id.
            text = self._text_chunks + str(msg.text).rstrip("\x00")
            if getattr(msg, "id", 0) and len(str(msg.text).rstrip("\x00")) == 50:
                self._text_chunks = text
                return
            self._text_chunks = ""
            text = text.strip()
            with self._lock:
                self.statustexts.append((now, text))
            log.info("autopilot says: %s", text)
        else:
            with self._lock:
                st = self.state
                if kind == "GPS_RAW_INT":
                    st.gps_fix = int(msg.fix_type)
                elif kind == "EKF_STATUS_REPORT":
                    st.ekf_flags = int(msg.flags)
                elif kind == "GLOBAL_POSITION_INT":
                    st.relative_alt_m = msg.relative_alt / 1000.0
                    st.amsl_alt_m = msg.alt / 1000.0
                elif kind == "EXTENDED_SYS_STATE":
                    st.landed_state = int(msg.landed_state)
                elif kind == "HOME_POSITION":
                    st.home = (int(msg.latitude), int(msg.longitude), msg.altitude / 1000.0)

    def snapshot(self) -> LinkState:
        with self._lock:
            return LinkState(**vars(self.state))

    def alive(self, within_s: float = 3.0) -> bool:
        with self._lock:
            return time.time() - self.state.heartbeat_s <= within_s

    def last_text(self) -> str:
        with self._lock:
            return self.statustexts[-1][1] if self.statustexts else "(none)"

    def wait_for(self, what: str, pred: Callable[[LinkState], bool], timeout_s: float,
                 poke: Callable[[], None] | None = None, poke_every_s: float = 1.0) -> LinkState:
        """Wait until ``pred(state)``; call ``poke`` every ``poke_every_s``; SetupError on time-out."""
        deadline = time.monotonic() + timeout_s
        next_poke = time.monotonic()
        while True:
            st = self.snapshot()
            if pred(st):
                return st
            now = time.monotonic()
            if now >= deadline:
                raise SetupError(f"{what}: not done within {timeout_s:.0f} s (mode {st.mode}, armed "
                                 f"{st.armed}, GPS fix {st.gps_fix}, EKF flags {st.ekf_flags:#x}, "
                                 f"relative alt {st.relative_alt_m}; last autopilot text: "
                                 f"{self.last_text()!r})")
            if poke is not None and now >= next_poke:
                next_poke = now + poke_every_s
                poke()
            time.sleep(0.05)

    # -- sending
    def send(self, fn: Callable[[Any], None]) -> None:
        with self._send_lock:
            fn(self.conn.mav)

    def command(self, cmd: int, *params: float, timeout_s: float = 2.0) -> int | None:
        """COMMAND_LONG to the autopilot (1, 1); the ACK's result, or None without an ACK."""
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        sent = time.time()
        self.send(lambda mav: mav.command_long_send(1, 1, cmd, 0, *p))
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                for t, c, r in self._acks:
                    if c == cmd and t >= sent:
                        return r
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(left)

    def message_interval(self, name: str, rate_hz: float) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL on this link; ``rate_hz`` 0 stops the message (-1)."""
        msg_id = MSG_ID[name]
        interval = 1e6 / rate_hz if rate_hz > 0 else -1
        self.send(lambda mav: mav.command_long_send(1, 1, MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id,
                                                    interval, 0, 0, 0, 0, 0))

    def request_message(self, name: str) -> None:
        msg_id = MSG_ID[name]
        self.send(lambda mav: mav.command_long_send(1, 1, MAV_CMD_REQUEST_MESSAGE, 0, msg_id,
                                                    0, 0, 0, 0, 0, 0))

    def set_mode(self, name: str) -> None:
        """MAV_CMD_DO_SET_MODE with the flavour's custom mode (the codec's table)."""
        custom = custom_mode_for(self.flavour, name)  # type: ignore[arg-type]
        if custom is None:
            raise SetupError(f"no custom mode named {name!r} for {self.flavour}")
        if self.flavour == "px4":
            main, sub = (custom >> 16) & 0xFF, (custom >> 24) & 0xFF
            self.command(MAV_CMD_DO_SET_MODE, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub,
                         timeout_s=0.5)
        else:
            self.command(MAV_CMD_DO_SET_MODE, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom,
                         timeout_s=0.5)

    def ensure_mode(self, name: str, timeout_s: float) -> None:
        """Set ``name`` and re-send every second until the HEARTBEAT reports it."""
        self.wait_for(f"switch to {name}", lambda s: s.mode == name, timeout_s,
                      poke=lambda: self.set_mode(name))

    def position_target(self, ned_m: np.ndarray) -> None:
        x, y, z = (float(c) for c in ned_m)
        self.send(lambda mav: mav.set_position_target_local_ned_send(
            0, 1, 1, MAV_FRAME_LOCAL_NED, POSITION_ONLY_MASK, x, y, z, 0, 0, 0, 0, 0, 0, 0, 0))

    def rc_centre(self) -> None:
        """RC_CHANNELS_OVERRIDE: roll, pitch, throttle, yaw centred; other channels untouched."""
        self.send(lambda mav: mav.rc_channels_override_send(
            1, 1, 1500, 1500, 1500, 1500, RC_IGNORE, RC_IGNORE, RC_IGNORE, RC_IGNORE))

    def lpn_arrays(self) -> np.ndarray:
        with self._lock:
            return np.asarray(self.lpn, dtype=np.float64).reshape(-1, 7)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        with contextlib.suppress(OSError):
            self.conn.close()


class Px4TruthLink:
    """HIL_STATE_QUATERNION from PX4 SIH's display link into a :class:`TruthStore`."""

    def __init__(self, url: str, truth: TruthStore, rate_hz: float,
                 peer: tuple[str, int] | None = None) -> None:
        self.truth = truth
        self.rate_hz = rate_hz
        self.conn = _connect(url, 192, 10.0, peer)
        self._asked = 0.0
        self._asks = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="px4-truth", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.conn.recv_match(type="HIL_STATE_QUATERNION", blocking=True, timeout=0.2)
            except (OSError, ValueError):
                time.sleep(0.2)
                continue
            if msg is None:
                continue
            now = time.time()
            self.truth.add(now, int(msg.lat), int(msg.lon), msg.alt / 1000.0,
                           (msg.vx / 100.0, msg.vy / 100.0, msg.vz / 100.0))
            if self._asks < 3 and now - self._asked > 5.0:
                # SET_MESSAGE_INTERVAL on the SIH link itself (the reply goes to our socket); asked
                # three times, 5 s apart, in case PX4 was not listening yet (25 Hz is its default).
                self._asked = now
                self._asks += 1
                msg_id = MSG_ID["HIL_STATE_QUATERNION"]
                with contextlib.suppress(OSError):
                    self.conn.mav.command_long_send(1, 1, MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id,
                                                    1e6 / self.rate_hz, 0, 0, 0, 0, 0)
                    # HIL_ACTUATOR_CONTROLS comes at 200 Hz on this link and is not read here.
                    self.conn.mav.command_long_send(1, 1, MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                    MSG_ID["HIL_ACTUATOR_CONTROLS"], -1, 0, 0, 0, 0, 0)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        with contextlib.suppress(OSError):
            self.conn.close()



def tcp_listening(port: int) -> bool:
    """Whether a TCP socket listens on ``port`` (read from /proc/net/tcp*, no connection made:
    connecting would take the first connection an ArduCopter SITL waits for)."""
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        with contextlib.suppress(OSError):
            for line in Path(name).read_text().splitlines()[1:]:
                cols = line.split()
                if len(cols) > 3 and cols[3] == "0A" and int(cols[1].rsplit(":", 1)[1], 16) == port:
                    return True
    return False


def udp_bindable(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def url_port(url: str) -> int:
    return int(url.rsplit(":", 1)[1])


class Sitl:
    """A SITL started with its launcher in a fresh run directory; :meth:`stop` kills it by pid."""

    def __init__(self, flavour: str, launcher: Path, run_dir: Path, urls: list[str]) -> None:
        self.flavour = flavour
        self.run_dir = run_dir
        self.pids: list[int] = []
        if not launcher.is_file():
            raise SetupError(f"launcher {launcher} not found (build the SITL first: docs/sitl.md)")
        for url in urls:
            port = url_port(url)
            busy = tcp_listening(port) if url.startswith("tcp:") else not udp_bindable(port)
            if busy:
                raise SetupError(f"{url} is already in use: another SITL or client runs; stop it, "
                                 f"or use --connect to fly the running one")
        log.info("starting %s: %s %s", FLAVOURS[flavour]["name"], launcher, run_dir)
        try:
            out = subprocess.run([str(launcher), str(run_dir)], capture_output=True, text=True,
                                 timeout=30, check=False)
        except subprocess.TimeoutExpired as exc:
            raise SetupError(f"{launcher} did not return within 30 s") from exc
        for name in (str(FLAVOURS[flavour]["pidfile"]), "wrapper.pid"):
            with contextlib.suppress(OSError, ValueError):
                self.pids.append(int((run_dir / name).read_text().strip()))
        if out.returncode != 0 or not self.pids:
            self.stop()
            raise SetupError(f"{launcher} failed (exit {out.returncode}): "
                             f"{(out.stderr or out.stdout).strip()[-400:]}")
        log.info("%s", out.stdout.strip().splitlines()[0] if out.stdout.strip() else "started")

    def alive(self) -> bool:
        return bool(self.pids) and _pid_alive(self.pids[0])

    def stop(self) -> None:
        """SIGTERM to the simulator (and the launcher's waiting shell), SIGKILL after 5 s."""
        for pid in self.pids:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(pid, signal.SIGTERM)
        deadline = time.monotonic() + 5.0
        while any(_pid_alive(p) for p in self.pids) and time.monotonic() < deadline:
            time.sleep(0.1)
        for pid in self.pids:
            if _pid_alive(pid):
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.kill(pid, signal.SIGKILL)
        if self.pids:
            log.info("stopped the SITL (pids %s)", ", ".join(map(str, self.pids)))
        self.pids = []


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # A zombie (exited, not reaped: the launcher's detached shell) counts as gone.
    with contextlib.suppress(OSError):
        stat = Path(f"/proc/{pid}/stat").read_text()
        return stat.rsplit(")", 1)[1].split()[0] != "Z"
    return True



@dataclass
class FrameRecord:
    t_s: float
    fov_margin_deg: float
    violation: bool
    detected: int


class CameraFeed:
    """Bearings from the truth at ``rate_hz`` through the project's camera model, on Zenoh.

    The camera is ideal and aimed at the mean true bearing (SITL has no gimbal); the
    truth is extrapolated with its velocity to the capture instant (samples come at
    25-50 Hz); frames are stamped with the capture time and put ``latency_s`` later.
    A truth older than 0.5 s gives no frame (the companion then holds on its bearing
    time-out, as it would with a dead camera).
    """

    def __init__(self, camera: Camera, truth: TruthStore, put: Callable[[bytes], None],
                 latency_s: float) -> None:
        self.camera = camera
        self.truth = truth
        self.put = put
        self.period_s = 1.0 / camera.params.rate_hz
        self.latency_s = latency_s
        self.frames: list[FrameRecord] = []
        self.stale = 0
        self.published = 0
        self.errors = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="camera", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        pending: deque[tuple[float, bytes]] = deque()
        next_t = time.time()
        fov = self.camera.params.fov_rad
        while not self._stop.is_set():
            now = time.time()
            if now >= next_t:
                next_t = max(next_t + self.period_s, now)
                truth = self.truth.latest()
                if truth is None or now - truth.t_s > 0.5:
                    self.stale += 1
                else:
                    pos = truth.position_m + truth.velocity_m_s * min(now - truth.t_s, 0.1)
                    true_b = self.camera.truth(pos)
                    axis = gimbal_axis(true_b)
                    if axis is not None:
                        frame = self.camera.capture(now, pos, axis, truth=true_b)
                        pending.append((now + self.latency_s, encode_bearings(frame)))
                        rec = FrameRecord(now, fov_margin_deg(true_b, fov),
                                          not bool(in_cone(true_b, axis, fov).all()),
                                          len(frame.detections))
                        with self._lock:
                            self.frames.append(rec)
            while pending and pending[0][0] <= time.time():
                payload = pending.popleft()[1]
                try:
                    self.put(payload)
                    self.published += 1
                except Exception as exc:  # a Zenoh hiccup costs one frame, not the run
                    self.errors += 1
                    if self.errors == 1:
                        log.warning("bearings put failed: %s", exc)
            wake = min([next_t] + [p[0] for p in list(pending)[:1]])
            time.sleep(min(0.005, max(0.0, wake - time.time())))

    def frame_records(self) -> list[FrameRecord]:
        with self._lock:
            return list(self.frames)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)



class StatusLog:
    """Every status the companion publishes, with its receive time (a Zenoh decode hook)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.items: list[tuple[float, StatusMessage]] = []

    def decode(self, payload: bytes) -> StatusMessage:
        status = decode_status(payload)
        with self._lock:
            self.items.append((time.time(), status))
        return status

    def snapshot(self) -> list[tuple[float, StatusMessage]]:
        with self._lock:
            return list(self.items)

    def latest(self) -> tuple[float, StatusMessage] | None:
        with self._lock:
            return self.items[-1] if self.items else None

    def first(self, pred: Callable[[StatusMessage], bool]) -> float | None:
        with self._lock:
            return next((t for t, s in self.items if pred(s)), None)


class CompanionProcess:
    """``python -m companion.cli fly MISSION --log LOG``, its own session, stderr to a file."""

    def __init__(self, mission: Path, flight_log: Path, stderr_path: Path) -> None:
        self.stderr_path = stderr_path
        self._err = stderr_path.open("w")
        self.started_s = time.time()
        # It inherits this process's nice value (--renice) and passes it to all its threads.
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "companion.cli", "fly", str(mission), "--log", str(flight_log)],
            cwd=REPO, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=self._err,
            start_new_session=True)
        self.exited_s: float | None = None
        log.info("homing fly started (pid %d): %s", self.proc.pid, mission)

    def poll(self) -> int | None:
        code = self.proc.poll()
        if code is not None and self.exited_s is None:
            self.exited_s = time.time()
            log.info("homing fly exited with status %d", code)
        return code

    def stop(self) -> int | None:
        """SIGINT (the companion brakes with zero-velocity setpoints and exits), SIGKILL after 8 s."""
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(8.0)
            except subprocess.TimeoutExpired:
                log.warning("homing fly ignored SIGINT for 8 s; killing it")
                self.proc.kill()
                self.proc.wait(5.0)
        self.poll()
        self._err.close()
        return self.proc.returncode



class Pilot:
    """What a ground-station user does before and after the companion flies."""

    control_mode: str
    hold_mode: str

    def __init__(self, link: AutopilotLink, truth: TruthStore, args: argparse.Namespace) -> None:
        self.link = link
        self.truth = truth
        self.args = args
        self.timeline: list[tuple[float, str]] = []
        self.airborne_s: float | None = None
        """When the takeoff height was reached (the hover window for the velocity bias starts)."""

    def note(self, what: str) -> None:
        self.timeline.append((time.time(), what))
        log.info("pilot: %s", what)

    def wait_truth(self) -> None:
        deadline = time.monotonic() + 30.0
        while self.truth.count == 0:
            if time.monotonic() > deadline:
                raise SetupError("no truth sample within 30 s (ArduCopter: SIM_STATE on the GCS "
                                 "link; PX4: HIL_STATE_QUATERNION on --truth-url)")
            time.sleep(0.1)

    def airborne(self, st: LinkState) -> bool:
        return st.armed and st.relative_alt_m is not None and st.relative_alt_m > 1.0

    def take_origin(self, st: LinkState) -> None:
        """The origin: the true takeoff point, or (already airborne) the autopilot's home."""
        if self.airborne(st):
            if st.home is None:
                self.link.request_message("HOME_POSITION")
                st = self.link.wait_for("HOME_POSITION", lambda s: s.home is not None, 10.0,
                                        poke=lambda: self.link.request_message("HOME_POSITION"))
            assert st.home is not None
            self.truth.projection = Projection(self.truth.kind, *st.home)
            self.note("already airborne: origin = the autopilot's HOME_POSITION (not the true "
                      "takeoff point)")
        else:
            proj = self.truth.set_origin_here()
            self.note(f"origin = true takeoff point {proj.describe()}")

    def local_offset(self) -> np.ndarray:
        """The autopilot's local frame minus the truth's, over the last second (NED m)."""
        lpn = self.link.lpn_arrays()
        t, pos, _ = self.truth.arrays()
        if len(lpn) == 0 or len(t) < 2:
            return np.zeros(3)
        recent = lpn[lpn[:, 0] >= lpn[-1, 0] - 1.0]
        recent = recent[(recent[:, 0] >= t[0]) & (recent[:, 0] <= t[-1])]
        if len(recent) == 0:
            return np.zeros(3)
        out: np.ndarray = (recent[:, 1:4] - interp_rows(recent[:, 0], t, pos)).mean(axis=0)
        return out

    def wait_still_at(self, target: np.ndarray, what: str, timeout_s: float,
                      still_timeout_s: float = 15.0, each: Callable[[], None] | None = None) -> None:
        """Until the truth is within --start-tol-m of ``target`` (SetupError after ``timeout_s``),
        then until it also stays under 0.2 m/s for --settle-s (after ``still_timeout_s`` more, a
        warning and on: PX4's SIH quad wanders at 0.1-0.25 m/s in Hold, docs/sitl.md). ``each`` is
        called every 50 ms (the pilot's setpoint refresh)."""
        tol, settle = self.args.start_tol_m, self.args.settle_s
        deadline = time.monotonic() + timeout_s
        still_deadline: float | None = None
        since: float | None = None
        while True:
            now = self.truth.latest()
            if now is not None:
                near = bool(np.linalg.norm(now.position_m - target) <= tol)
                if near and still_deadline is None:
                    still_deadline = time.monotonic() + still_timeout_s
                ok = near and bool(np.linalg.norm(now.velocity_m_s) < REST_SPEED_M_S)
                since = (since or time.monotonic()) if ok else None
                where = (f"at {np.round(now.position_m, 2).tolist()} "
                         f"({np.linalg.norm(now.position_m - target):.2f} m from the target)")
                if since is not None and time.monotonic() - since >= settle:
                    self.note(f"{what}: still {where}")
                    return
                if near and still_deadline is not None and time.monotonic() > still_deadline:
                    self.note(f"{what}: within {tol} m but not still for {settle:g} s in "
                              f"{still_timeout_s:.0f} s; going on {where}")
                    return
            if still_deadline is None and time.monotonic() > deadline:
                where_now = np.round(now.position_m, 2).tolist() if now is not None else None
                raise SetupError(f"{what}: not within {tol} m of {target.tolist()} after "
                                 f"{timeout_s:.0f} s (truth at {where_now})")
            if not self.link.alive(5.0):
                raise SetupError(f"{what}: the autopilot's heartbeat stopped")
            if each is not None:
                each()
            time.sleep(0.05)

    def start_tracker(self, start: np.ndarray, send: Callable[[np.ndarray], None],
                      min_change_m: float) -> Callable[[], None]:
        """A refresh of the local-frame setpoint for the true ``start``, at most once a second.

        The setpoint is the start plus the autopilot's local frame minus the truth's, so the
        truth reaches the start although the estimate drifts (PX4's EKF wandered 0.5-1 m from
        the SIH truth; with a setpoint fixed at takeoff the truth took 86 s to come within 0.5 m).
        """
        next_s = 0.0
        sent: np.ndarray | None = None

        def refresh() -> None:
            nonlocal next_s, sent
            if time.monotonic() < next_s:
                return
            next_s = time.monotonic() + 1.0
            target = start + self.local_offset()
            if sent is None or float(np.linalg.norm(target - sent)) >= min_change_m:
                sent = target
                send(target)

        return refresh

    def prepare(self) -> None:
        raise NotImplementedError

    def fly_to_start(self, start: np.ndarray) -> None:
        raise NotImplementedError

    def engage(self, statuses: StatusLog, companion: CompanionProcess) -> None:
        """Give the companion control (the pilot's part after ``homing fly`` started)."""

    def tick(self) -> None:
        """Called every loop iteration while the companion flies."""

    def finish(self) -> None:
        """Leave the vehicle in a hold mode (``--connect``; a launched SITL is killed anyway)."""
        st = self.link.snapshot()
        if st.mode == self.control_mode and self.link.alive():
            with contextlib.suppress(SetupError):
                self.link.ensure_mode(self.hold_mode, 10.0)
                self.note(f"left the vehicle in {self.hold_mode}")


class ArduPilotPilot(Pilot):
    control_mode = "GUIDED"
    hold_mode = "LOITER"

    def __init__(self, link: AutopilotLink, truth: TruthStore, args: argparse.Namespace) -> None:
        super().__init__(link, truth, args)
        self._next_rc = 0.0
        self._rc = False

    def streams(self) -> None:
        # SIM_STATE is in no stream by default (GCS_MAVLink_Parameters.cpp lists SIMSTATE, 164,
        # in EXTRA1, not SIM_STATE): it is asked for by id. Re-sent at each step: harmless.
        link = self.link
        link.message_interval("SIM_STATE", self.args.truth_hz)
        link.message_interval("LOCAL_POSITION_NED", 25.0)
        for name, hz in (("GLOBAL_POSITION_INT", 5.0), ("GPS_RAW_INT", 2.0),
                         ("EKF_STATUS_REPORT", 2.0), ("EXTENDED_SYS_STATE", 2.0), ("SYS_STATUS", 1.0)):
            link.message_interval(name, hz)

    def prepare(self) -> None:
        link = self.link
        link.wait_for("autopilot heartbeat", lambda s: s.mode is not None, 60.0)
        self.streams()
        self.wait_truth()
        st = link.snapshot()
        if not self.airborne(st):
            self.note("waiting for GPS fix and EKF horizontal position (about 42 s after start)")
            link.wait_for("GPS fix and EKF position",
                          lambda s: s.gps_fix >= 3 and bool(s.ekf_flags & EKF_POS_HORIZ_ABS)
                          and not s.ekf_flags & EKF_CONST_POS_MODE, 180.0,
                          poke=self.streams, poke_every_s=10.0)
        # GUIDED until HEARTBEAT says so: a request sent before the firmware's STABILIZE reset
        # (about 2.5 s after the first connection) is lost.
        link.ensure_mode("GUIDED", 30.0)
        self.note("GUIDED")
        if not link.snapshot().armed:
            self._arm()
        st = link.snapshot()
        self.take_origin(st)
        if not self.airborne(st):
            height = -float(self.args.start[2])
            result = link.command(MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, height, timeout_s=3.0)
            if result != MAV_RESULT_ACCEPTED:
                raise SetupError(f"NAV_TAKEOFF {height:.1f} m refused (result {result}; last text "
                                 f"{link.last_text()!r})")
            self.note(f"NAV_TAKEOFF to {height:.1f} m")
            link.wait_for(f"takeoff to {height:.1f} m",
                          lambda s: s.relative_alt_m is not None and s.relative_alt_m >= height - 0.5,
                          60.0)
            self.note("takeoff height reached")
        self.airborne_s = time.time()
        self._rc = self.args.rc_centre

    def _arm(self) -> None:
        link = self.link
        deadline = time.monotonic() + 120.0
        attempts = 0
        while True:
            if link.snapshot().mode != "GUIDED":
                link.ensure_mode("GUIDED", 10.0)
            attempts += 1
            result = link.command(MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout_s=3.0)
            if result == MAV_RESULT_ACCEPTED:
                with contextlib.suppress(SetupError):
                    link.wait_for("armed", lambda s: s.armed, 3.0)
                    self.note(f"armed after {attempts} attempt(s)")
                    return
            if time.monotonic() > deadline:
                raise SetupError(f"arming refused for 120 s ({attempts} attempts; last result {result}, "
                                 f"last text {link.last_text()!r})")
            time.sleep(2.0)

    def fly_to_start(self, start: np.ndarray) -> None:
        # GUIDED holds a position target with no time-out; re-sent only when the frame offset moved
        # by 10 cm or more (each new target restarts the position controller's path).
        refresh = self.start_tracker(start, self.link.position_target, 0.1)
        refresh()
        self.note(f"GUIDED position setpoint to the start {start.tolist()}")
        self.wait_still_at(start, "at the start", 90.0, each=refresh)

    def finish(self) -> None:
        """GUIDED with a position setpoint where the vehicle is: it holds there with no RC (LOITER
        would descend on the default RC throttle of 1000 once the override lapses)."""
        st = self.link.snapshot()
        if not (st.armed and self.link.alive()):
            return
        with contextlib.suppress(SetupError):
            self.link.ensure_mode("GUIDED", 10.0)
            lpn = self.link.lpn_arrays()
            if len(lpn):
                self.link.position_target(lpn[-1, 1:4])
            self.note("left the vehicle in GUIDED, holding its position")

    def tick(self) -> None:
        if self._rc and time.monotonic() >= self._next_rc:
            # RC_OVERRIDE_TIME is 3 s by default; 2 Hz keeps the override alive.
            self._next_rc = time.monotonic() + 0.5
            self.link.rc_centre()


class Px4Pilot(Pilot):
    control_mode = "OFFBOARD"
    hold_mode = "AUTO_LOITER"

    def __init__(self, link: AutopilotLink, truth: TruthStore, args: argparse.Namespace) -> None:
        super().__init__(link, truth, args)
        self._target: np.ndarray | None = None
        self._stream_stop = threading.Event()
        self._stream: threading.Thread | None = None

    def prepare(self) -> None:
        link = self.link
        link.wait_for("autopilot heartbeat", lambda s: s.mode is not None, 60.0)
        self.streams()
        self.wait_truth()
        st = link.wait_for("GPS fix and home position", lambda s: s.gps_fix >= 3 and s.home is not None,
                           120.0, poke=lambda: link.request_message("HOME_POSITION"), poke_every_s=3.0)
        if not st.armed:
            deadline = time.monotonic() + 120.0
            attempts = 0
            while True:
                attempts += 1
                # PX4 refuses for a few seconds ("heading estimate not stable").
                result = link.command(MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout_s=3.0)
                if result == MAV_RESULT_ACCEPTED:
                    break
                if time.monotonic() > deadline:
                    raise SetupError(f"arming refused for 120 s ({attempts} attempts; last result "
                                     f"{result}, last text {link.last_text()!r})")
                time.sleep(1.0)
            self.note(f"arm accepted after {attempts} attempt(s)")
        st = link.snapshot()
        self.take_origin(st)
        if not self.airborne(st):
            height = -float(self.args.start[2])
            amsl = st.amsl_alt_m
            if amsl is None:
                raise SetupError("no GLOBAL_POSITION_INT altitude to take off from")
            # AMSL target from the vehicle's own current altitude: HOME_POSITION's altitude
            # wanders by metres in this SITL (docs/sitl.md); the fly-to-start corrects the rest.
            nan = float("nan")
            result = link.command(MAV_CMD_NAV_TAKEOFF, -1, 0, 0, nan, nan, nan, amsl + height,
                                  timeout_s=3.0)
            if result != MAV_RESULT_ACCEPTED:
                raise SetupError(f"NAV_TAKEOFF refused (result {result}; last text {link.last_text()!r})")
            self.note(f"NAV_TAKEOFF to {amsl + height:.1f} m AMSL ({height:.1f} m up)")
            link.wait_for("takeoff", lambda s: s.relative_alt_m is not None
                          and s.relative_alt_m >= height - 1.0 and s.mode == "AUTO_LOITER", 90.0)
            self.note("takeoff done, in Hold")
        self.airborne_s = time.time()

    def streams(self) -> None:
        # px4-rc.mavlink streams ATTITUDE, ATTITUDE_QUATERNION, ATTITUDE_TARGET,
        # POSITION_TARGET_LOCAL_NED, SERVO_OUTPUT_RAW, GLOBAL_POSITION_INT and LOCAL_POSITION_NED
        # at 50 Hz each on the GCS link: some 400 messages a second that pymavlink decodes in
        # Python. On a loaded machine that starved this script's camera thread (the companion
        # lost its bearings for > 0.3 s); only what the pilot reads is kept.
        for name in ("ATTITUDE", "ATTITUDE_QUATERNION", "ATTITUDE_TARGET", "POSITION_TARGET_LOCAL_NED",
                     "SERVO_OUTPUT_RAW"):
            self.link.message_interval(name, 0.0)
        self.link.message_interval("GLOBAL_POSITION_INT", 5.0)
        self.link.message_interval("EXTENDED_SYS_STATE", 5.0)

    def _stream_run(self) -> None:
        while not self._stream_stop.wait(0.1):
            if self._target is not None:
                with contextlib.suppress(OSError):
                    self.link.position_target(self._target)

    def fly_to_start(self, start: np.ndarray) -> None:
        link = self.link

        def set_target(target: np.ndarray) -> None:
            self._target = target

        refresh = self.start_tracker(start, set_target, 0.0)
        refresh()
        self._stream = threading.Thread(target=self._stream_run, name="px4-pilot-stream", daemon=True)
        self._stream.start()
        try:
            time.sleep(PX4_OFFBOARD_STREAM_S)
            link.ensure_mode("OFFBOARD", 20.0)
            self.note(f"OFFBOARD with the pilot's position setpoints (10 Hz) to the start {start.tolist()}")
            self.wait_still_at(start, "at the start", 90.0, each=refresh)
            link.ensure_mode("AUTO_LOITER", 10.0)
            self.note("Hold (AUTO_LOITER)")
        finally:
            self._stream_stop.set()
            self._stream.join(2.0)
        self.wait_still_at(start, "still in Hold", 60.0)

    def engage(self, statuses: StatusLog, companion: CompanionProcess) -> None:
        """Select OFFBOARD once the companion has streamed its stop setpoints for 1.5 s."""
        deadline = time.monotonic() + 30.0
        since: float | None = None
        while True:
            got = statuses.latest()
            waiting = got is not None and got[1].state == "WAIT_MODE"
            since = (since or time.monotonic()) if waiting else None
            if since is not None and time.monotonic() - since >= PX4_OFFBOARD_STREAM_S:
                break
            if companion.poll() is not None:
                raise SetupError("homing fly exited before the pilot could select OFFBOARD")
            if time.monotonic() > deadline:
                state = got[1].state if got else "no status"
                raise SetupError(f"the companion did not wait in WAIT_MODE within 30 s ({state})")
            time.sleep(0.05)
        self.link.ensure_mode("OFFBOARD", 20.0)
        self.note("OFFBOARD selected for the companion")



def time_to_rest(t: np.ndarray, pos: np.ndarray, vel: np.ndarray, home: np.ndarray,
                 radius_m: float) -> float | None:
    """When the first stretch of >= 1 s within ``radius_m`` at speed < 0.2 m/s began."""
    ok = (np.linalg.norm(pos - home, axis=1) <= radius_m) & (np.linalg.norm(vel, axis=1) < REST_SPEED_M_S)
    since: float | None = None
    for ti, good in zip(t, ok, strict=True):
        if good:
            since = ti if since is None else since
            if ti - since >= REST_HOLD_S:
                return float(since)
        else:
            since = None
    return None


def still_mask(t: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """Samples inside stretches of >= STILL_MIN_S where the true speed stays under 0.1 m/s."""
    mask = np.zeros(len(t), dtype=bool)
    start = None
    for i, slow in enumerate(np.append(speed < STILL_TRUE_SPEED_M_S, False)):
        if slow and start is None:
            start = i
        elif not slow and start is not None:
            if t[i - 1] - t[start] >= STILL_MIN_S:
                mask[start:i] = True
            start = None
    return mask


def velocity_bias(lpn: np.ndarray, t: np.ndarray, vel: np.ndarray, t_from: float,
                  t_to: float) -> dict[str, Any]:
    """Reported (LOCAL_POSITION_NED) minus true velocity while truly still, in [t_from, t_to]."""
    rows = lpn[(lpn[:, 0] >= max(t_from, t[0])) & (lpn[:, 0] <= min(t_to, t[-1]))]
    if len(rows) < 2:
        return {"still_s": 0.0, "samples": 0}
    true_v = interp_rows(rows[:, 0], t, vel)
    mask = still_mask(rows[:, 0], np.linalg.norm(true_v, axis=1))
    err_all = rows[:, 4:7] - true_v
    out: dict[str, Any] = {
        "all_mean_error_ned_m_s": np.round(err_all.mean(axis=0), 4).tolist(),
        "all_std_error_ned_m_s": np.round(err_all.std(axis=0), 4).tolist(),
        "all_samples": len(rows),
    }
    if mask.sum() < 2:
        return {**out, "still_s": 0.0, "samples": 0}
    err = err_all[mask]
    rep = rows[mask, 4:7]
    dt = np.diff(rows[:, 0])
    still_s = float(np.sum(dt[mask[:-1] & mask[1:]]))
    mean = err.mean(axis=0)
    return {**out, "still_s": round(still_s, 1), "samples": int(mask.sum()),
            "mean_error_ned_m_s": np.round(mean, 4).tolist(),
            "horizontal_bias_m_s": round(float(np.hypot(mean[0], mean[1])), 4),
            "bias_norm_m_s": round(float(np.linalg.norm(mean)), 4),
            "std_error_ned_m_s": np.round(err.std(axis=0), 4).tolist(),
            "mean_reported_ned_m_s": np.round(rep.mean(axis=0), 4).tolist(),
            "mean_true_speed_m_s": round(float(np.linalg.norm(true_v[mask], axis=1).mean()), 4)}


def stream_gaps(t: np.ndarray, t_from: float, t_to: float, gap_s: float = 0.25) -> dict[str, Any]:
    """Gaps longer than ``gap_s`` in a sample stream within [t_from, t_to]: a stalled SITL (the
    truth and LOCAL_POSITION_NED stop together; seen at load averages of 8 on 2 cores)."""
    sel = t[(t >= t_from) & (t <= t_to)]
    if len(sel) < 2:
        return {"count": 0, "max_s": 0.0, "total_s": 0.0}
    g = np.diff(sel)
    big = g[g > gap_s]
    return {"count": len(big), "max_s": round(float(big.max()), 2) if len(big) else 0.0,
            "total_s": round(float(big.sum()), 2)}


def flight_log_events(path: Path) -> list[dict[str, Any]]:
    """The event lines of the companion's flight log."""
    out: list[dict[str, Any]] = []
    with contextlib.suppress(OSError), path.open(encoding="utf-8") as fh:
        for line in fh:
            if '"kind":"event"' in line:
                with contextlib.suppress(ValueError):
                    out.append(json.loads(line))
    return out


def interruptions(events: list[dict[str, Any]], t_from: float, t_to: float) -> dict[str, int]:
    """Why the companion left HOMING (to HOLD or WAIT_LINK) in [t_from, t_to], counted by reason."""
    counts: dict[str, int] = {}
    for e in events:
        if (e.get("event") == "state" and e.get("from") == "HOMING" and e.get("to") in ("HOLD", "WAIT_LINK",
                                                                                       "WAIT_MODE")
                and t_from <= float(e.get("t", 0.0)) <= t_to):
            counts[str(e.get("reason"))] = counts.get(str(e.get("reason")), 0) + 1
    return counts


def renice(pid: int, niceness: int) -> None:
    """Set the nice value of every thread of ``pid`` (Linux: a nice value is per thread)."""
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError, ValueError):
            os.setpriority(os.PRIO_PROCESS, int(task.name), niceness)


def flight_log_tail(path: Path, t_end: float, window_s: float) -> dict[str, Any] | None:
    """The last ``window_s`` of HOMING ticks before ``t_end`` (UNIX s) in the companion's log."""
    rows: list[dict[str, Any]] = []
    try:
        with path.open(encoding="utf-8") as fh:
            for line in fh:
                if '"kind":"tick"' not in line or '"state":"HOMING"' not in line:
                    continue
                with contextlib.suppress(ValueError):
                    rows.append(json.loads(line))
    except OSError:
        return None
    rows = [r for r in rows if r.get("t") is not None and r["t"] <= t_end]
    if not rows:
        return None
    last = rows[-1]["t"]
    rows = [r for r in rows if r["t"] >= last - window_s]

    def mean(key: str, fn: Callable[[Any], float] = float) -> float | None:
        vals = [fn(r[key]) for r in rows if r.get(key) is not None]
        return round(float(np.mean(vals)), 5) if vals else None

    def norm(v: Any) -> float:
        return float(np.linalg.norm(np.asarray(v, dtype=np.float64)))

    return {"window_s": round(last - rows[0]["t"], 1), "ticks": len(rows),
            "angle_to_home_deg_mean": mean("angle_to_home_deg"),
            "delta_min_mean": mean("delta_min"), "delta_range_mean": mean("delta_range"),
            "g_t_mean": mean("g_t"), "accel_cmd_mean_mps2": mean("accel_cmd", norm),
            "reported_speed_mean_mps": mean("velocity", norm)}


class RunRecord:
    """Everything a run gathered, for :func:`measure` (filled in as the run goes)."""

    def __init__(self, args: argparse.Namespace, world: World, files: dict[str, str]) -> None:
        self.args = args
        self.world = world
        self.files = files
        self.truth = TruthStore(args.autopilot)
        self.link: AutopilotLink | None = None
        self.pilot: Pilot | None = None
        self.statuses = StatusLog()
        self.camera: CameraFeed | None = None
        self.companion: CompanionProcess | None = None
        self.companion_exit: int | None = None
        self.fly_started_s: float | None = None
        self.homing_end_s: float | None = None
        self.end_reason = ""
        self.hover_from_s: float | None = None
        self.interrupted = False
        self.renice_later: list[int] = []
        self.load_average: dict[str, list[float]] = {"start": [round(x, 2) for x in os.getloadavg()]}
        self.cpu_start = (time.process_time(), time.monotonic())
        self.cpu_percent: float | None = None

    def link_modes(self) -> list[tuple[float, str, bool]]:
        return list(self.link.modes) if self.link is not None else []

    def pilot_timeline(self) -> list[tuple[float, str]]:
        return list(self.pilot.timeline) if self.pilot is not None else []


def measure(run: RunRecord) -> tuple[dict[str, Any], EpisodeRecorder | None]:
    """The summary dict (CONTRACT section 8 metrics plus the SITL measures)."""
    args, world, link, pilot = run.args, run.world, run.link, run.pilot
    statuses = run.statuses.snapshot()
    t0 = next((t for t, s in statuses if s.state == "HOMING"), None)
    out: dict[str, Any] = {"autopilot": args.autopilot, "reached_homing": t0 is not None}
    if link is None or pilot is None:
        return out, None
    modes = run.link_modes()
    ref = t0 if t0 is not None else (run.fly_started_s or 0.0)
    out["modes"] = [{"t_s": round(t - ref, 2), "mode": m, "armed": a} for t, m, a in modes]
    states: list[dict[str, Any]] = []
    for t, s in statuses:
        if not states or states[-1]["state"] != s.state:
            states.append({"t_s": round(t - ref, 2), "state": s.state})
    out["companion_states"] = states
    out["pilot"] = [{"t_s": round(t - ref, 2), "what": w} for t, w in pilot.timeline]
    failure = (companion_failure(run.companion_exit, run.companion.stderr_path)
               if run.companion is not None else "not started")
    stderr_text = ""
    if run.companion is not None:
        with contextlib.suppress(OSError):
            stderr_text = run.companion.stderr_path.read_text(errors="replace")
    out["companion"] = {"exit_status": run.companion_exit, "failure": failure,
                        "traceback": "Traceback (most recent call last)" in stderr_text}
    try:
        tq, pos, vel = run.truth.arrays()
    except SetupError:
        return out, None
    out["truth_rate_hz"] = round(len(tq) / max(1e-9, tq[-1] - tq[0]), 1) if len(tq) > 1 else None
    lpn = link.lpn_arrays()
    out["local_position_rate_hz"] = (round(len(lpn) / max(1e-9, lpn[-1, 0] - lpn[0, 0]), 1)
                                     if len(lpn) > 1 else None)
    end = run.homing_end_s or time.time()
    if run.hover_from_s is not None:
        out["velocity_bias_hover"] = velocity_bias(lpn, tq, vel, run.hover_from_s,
                                                   run.fly_started_s or end)
    if t0 is None:
        return out, None
    out["velocity_bias_homing"] = velocity_bias(lpn, tq, vel, t0, end)
    rec = EpisodeRecorder(world.home_m, world.file.arrival_radius_m, keep_trace=True)
    sel = (tq >= t0) & (tq <= end)
    ts, ps, vs = tq[sel], pos[sel], vel[sel]
    k = 0
    current: StatusMessage | None = None
    for ti, pi, vi in zip(ts, ps, vs, strict=True):
        while k < len(statuses) and statuses[k][0] <= ti:
            current = statuses[k][1]
            k += 1
        sending = current is not None and current.state in ("HOMING", "HOLD", "ARRIVED")
        accel = np.asarray(current.accel_cmd_ned_m_s2) if sending and current is not None else None
        rec.sample(float(ti - t0), pi, vi, accel)
    declared_t = next((tt for tt, s in statuses if s.extra.get("declared") or s.state == "ARRIVED"),
                      None)
    if declared_t is not None and len(tq) > 1:
        rec.declare(declared_t - t0, interp_rows(np.array([declared_t]), tq, pos)[0])
    last = statuses[-1][1]
    rec.setpoints_sent = int(last.extra.get("setpoints_sent", 0))
    rec.bearing_msgs_rejected = int(last.extra.get("bearing_msgs_rejected", 0))
    if run.camera is not None:
        for fr in run.camera.frame_records():
            if t0 <= fr.t_s <= end:
                rec.frame(fr.t_s - t0, fr.fov_margin_deg, fr.violation)
    metrics = rec.finish()
    out["metrics"] = metrics
    out["homing_duration_s"] = round(end - t0, 1)
    out["end_reason"] = run.end_reason
    out["time_to_rest_0p3m_s"] = _r(time_to_rest(ts - t0, ps, vs, world.home_m, 0.3))
    out["time_to_rest_0p5m_s"] = _r(time_to_rest(ts - t0, ps, vs, world.home_m, 0.5))
    out["declared"] = declared_t is not None
    out["declared_time_s"] = _r(declared_t - t0 if declared_t is not None else None)
    out["error_at_declaration_m"] = metrics["error_at_declaration_m"]
    out["start_truth_m"] = np.round(ps[0], 3).tolist() if len(ps) else None
    out["final_truth_m"] = np.round(ps[-1], 3).tolist() if len(ps) else None
    tail = max(0.0, (ts[-1] - ts[0]) - 30.0) if len(ts) else 0.0
    last30 = ts - ts[0] >= tail if len(ts) else np.zeros(0, dtype=bool)
    if last30.any():
        d = np.linalg.norm(ps[last30] - world.home_m, axis=1)
        out["last_30s"] = {"window_s": round(float(ts[last30][-1] - ts[last30][0]), 1),
                           "mean_error_m": round(float(d.mean()), 3),
                           "max_error_m": round(float(d.max()), 3),
                           "drift_m": round(float(np.linalg.norm(ps[last30][-1] - ps[last30][0])), 3),
                           "mean_true_speed_mps": round(float(np.linalg.norm(vs[last30], axis=1).mean()), 3)}
    control = pilot.control_mode
    handover: dict[str, Any] = {"expected": None, "mode": None, "t_s": None, "after_arrived_s": None}
    then = str(args.mission_final["arrival"]["then"])
    if then in ("hold", "land"):
        handover["expected"] = intent_mode(args.autopilot, then)  # type: ignore[arg-type]
    if declared_t is not None:
        after = [(tm, m) for tm, m, _ in modes if tm >= declared_t and m != control]
        if after:
            handover.update(mode=after[0][1], t_s=_r(after[0][0] - t0),
                            after_arrived_s=_r(after[0][0] - declared_t))
            tsel = (tq >= after[0][0]) & (tq <= after[0][0] + args.handover_wait_s)
            if tsel.sum() > 1:
                handover["drift_after_m"] = round(float(np.linalg.norm(pos[tsel][-1] - pos[tsel][0])), 3)
                handover["watched_s"] = round(float(tq[tsel][-1] - tq[tsel][0]), 1)
    out["handover"] = handover
    out["sitl_stalls"] = {"truth": stream_gaps(tq, t0, end),
                          "local_position_ned": stream_gaps(lpn[:, 0], t0, end)}
    events = flight_log_events(Path(run.files["flight_log"]))
    out["homing_interruptions"] = interruptions(events, t0, end)
    out["load_average"] = run.load_average
    out["script_cpu_percent"] = run.cpu_percent
    out["flight_log_tail"] = flight_log_tail(Path(run.files["flight_log"]),
                                             declared_t if declared_t is not None else end, 20.0)
    out["status_extra"] = dict(last.extra)
    if run.camera is not None:
        out["camera"] = {"frames": len(run.camera.frame_records()), "published": run.camera.published,
                         "stale": run.camera.stale, "put_errors": run.camera.errors}
    return out, rec


def _r(x: float | None, digits: int = 2) -> float | None:
    return None if x is None else round(float(x), digits)


def verdict(summary: dict[str, Any], radius_m: float) -> list[str]:
    """Why the run is not a success (empty: declared within the radius, handed over, clean exit)."""
    why = []
    if not summary.get("reached_homing"):
        why.append("the companion never reached HOMING")
    if not summary.get("declared"):
        why.append("no arrival declared")
    elif (summary.get("error_at_declaration_m") or 0.0) > radius_m:
        why.append(f"declared {summary['error_at_declaration_m']} m from home (radius {radius_m} m)")
    ho = summary.get("handover", {})
    if summary.get("declared") and ho.get("expected") and ho.get("mode") != ho.get("expected"):
        why.append(f"hand-over reached {ho.get('mode')}, expected {ho.get('expected')}")
    comp = summary.get("companion", {})
    if comp.get("failure"):
        why.append(f"companion failed: {comp['failure']}")
    return why


def print_summary(s: dict[str, Any], why: list[str]) -> None:
    name = FLAVOURS[s["autopilot"]]["name"]
    print(f"\n=== {name}: {'SUCCESS' if not why else 'NOT DONE: ' + '; '.join(why)}")
    m = s.get("metrics")
    if m is None:
        print("  no homing phase; see the log above")
    else:
        print(f"  truth: {'ARRIVED' if m['arrived'] else 'did not arrive'}"
              + (f" at {m['time_to_arrival_s']} s" if m["time_to_arrival_s"] is not None else "")
              + f"; rest within 0.3 m at {s['time_to_rest_0p3m_s']} s, within 0.5 m at "
              f"{s['time_to_rest_0p5m_s']} s; final error {m['final_error_m']} m after "
              f"{s['homing_duration_s']} s ({s['end_reason']})")
        declared = (f"declared at {s['declared_time_s']} s, {s['error_at_declaration_m']} m from home"
                    if s["declared"] else "no arrival declared")
        ho = s["handover"]
        hand = (f"hand-over to {ho['mode']} {ho['after_arrived_s']} s after ARRIVED"
                if ho.get("mode") else "no hand-over seen")
        print(f"  companion: {declared}; {hand} (expected {ho.get('expected')})")
        print(f"  path {m['path_length_m']} m for {m['straight_line_m']} m straight; max speed "
              f"{m['max_speed_mps']} m/s; max |accel cmd| {m['max_accel_cmd_mps2']} m/s2; setpoints "
              f"{m['setpoints_sent']}; FOV violations {m['fov_violations']}, min margin "
              f"{m['min_fov_margin_deg']} deg; bearings rejected {m['bearing_msgs_rejected']}")
        if "last_30s" in s:
            l30 = s["last_30s"]
            print(f"  last {l30['window_s']} s: mean error {l30['mean_error_m']} m (max "
                  f"{l30['max_error_m']}), drift {l30['drift_m']} m, mean true speed "
                  f"{l30['mean_true_speed_mps']} m/s")
        tail = s.get("flight_log_tail")
        if tail:
            print(f"  last {tail['window_s']} s of HOMING (flight log): angle to home "
                  f"{tail['angle_to_home_deg_mean']} deg, delta_min {tail['delta_min_mean']}, "
                  f"|accel cmd| {tail['accel_cmd_mean_mps2']} m/s2, reported speed "
                  f"{tail['reported_speed_mean_mps']} m/s")
    for key, label in (("velocity_bias_hover", "hover before homing"), ("velocity_bias_homing", "homing")):
        vb = s.get(key)
        if not vb:
            continue
        if vb.get("samples"):
            print(f"  reported-velocity bias while truly still ({label}, {vb['still_s']} s): "
                  f"{vb['mean_error_ned_m_s']} m/s NED, horizontal {vb['horizontal_bias_m_s']} m/s "
                  f"(std {vb['std_error_ned_m_s']}; mean reported {vb['mean_reported_ned_m_s']})")
        else:
            print(f"  reported-velocity bias ({label}): never truly still (true speed < "
                  f"{STILL_TRUE_SPEED_M_S} m/s for {STILL_MIN_S} s); reported minus true over all "
                  f"{vb.get('all_samples', 0)} samples: mean {vb.get('all_mean_error_ned_m_s')} std "
                  f"{vb.get('all_std_error_ned_m_s')} m/s")
    stalls = s.get("sitl_stalls", {}).get("truth")
    if stalls and stalls["count"]:
        print(f"  WARNING: the truth stream paused {stalls['count']} times during homing (gaps > 0.25 s, "
              f"longest {stalls['max_s']} s, {stalls['total_s']} s in all: a starved SITL or script; load "
              f"average "
              f"{s.get('load_average')}); the companion left HOMING for: {s.get('homing_interruptions')}")
    elif s.get("homing_interruptions"):
        print(f"  the companion left HOMING for: {s['homing_interruptions']}")
    comp = s["companion"]
    print(f"  companion exit status {comp['exit_status']}, traceback on stderr: "
          f"{'yes' if comp['traceback'] else 'no'}; truth {s.get('truth_rate_hz')} Hz, "
          f"LOCAL_POSITION_NED {s.get('local_position_rate_hz')} Hz; this script "
          f"{s.get('script_cpu_percent')} % of a core")
    print("  modes: " + ", ".join(f"{x['mode']}{'' if x['armed'] else ' (disarmed)'}@{x['t_s']}"
                                  for x in s["modes"]))
    print("  companion states: " + ", ".join(f"{x['state']}@{x['t_s']}" for x in s["companion_states"]))



def parse_vec(text: str) -> list[float]:
    parts = [float(x) for x in text.replace(" ", "").split(",")]
    if len(parts) != 3 or not all(math.isfinite(x) for x in parts):
        raise argparse.ArgumentTypeError(f"expected N,E,D (three numbers), got {text!r}")
    return parts


def parse_landmark(text: str) -> tuple[str, list[float]]:
    name, sep, rest = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected ID=N,E,D, got {text!r}")
    return name, parse_vec(rest)


def parse_set(text: str) -> tuple[list[str], Any]:
    key, sep, value = text.partition("=")
    if not sep or not key or any(not p for p in key.split(".")):
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE with a dotted mission key, got {text!r}")
    return key.split("."), yaml.safe_load(value)


def apply_set(raw: dict[str, Any], path: list[str], value: Any) -> None:
    node = raw
    for part in path[:-1]:
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if not isinstance(child, dict):
            raise ConfigError(f"--set {'.'.join(path)}: {part} is not a mapping in the mission")
        node = child
    node[path[-1]] = value


def build_scenario(args: argparse.Namespace) -> World:
    """The scenario as a World (validated like a world file: cone at home and start, mission)."""
    raw: dict[str, Any] = {}
    if args.world is not None:
        with args.world.open(encoding="utf-8") as fh:
            given = yaml.safe_load(fh) or {}
        raw.update({k: given[k] for k in ("landmarks", "home", "start", "arrival_radius_m") if k in given})
        if "mission" in given and args.mission is None:
            args.mission = (args.world.resolve().parent / given["mission"]).resolve()
        if args.fov_deg is None and isinstance(given.get("camera"), dict):
            args.fov_deg = given["camera"].get("fov_deg")
    raw.setdefault("landmarks", DEFAULT_LANDMARKS)
    raw.setdefault("home", DEFAULT_HOME)
    raw.setdefault("start", DEFAULT_START)
    if args.landmark:
        raw["landmarks"] = dict(args.landmark)
    if args.home is not None:
        raw["home"] = args.home
    if args.start is not None:
        raw["start"] = args.start
    if len(raw["home"]) != 3:
        raise ConfigError("home: the SITL flight needs a 3-D scenario")
    args.start = raw["start"]
    raw["mission"] = str(args.mission or DEFAULT_MISSION)
    raw["camera"] = {"fov_deg": args.fov_deg or 90.0, "rate_hz": args.rate_hz,
                     "noise_deg": args.noise_deg, "dropout": args.dropout,
                     "latency_ms": args.latency_ms, "false_rate": 0.0}
    raw["mavlink"] = {"flavour": args.autopilot}
    raw["max_time_s"] = args.max_time_s
    raw["seed"] = args.seed
    world = build_world(raw, "scenario", REPO)
    args.world_raw = raw
    return world


def build_mission_raw(args: argparse.Namespace, world: World, zenoh_port: int) -> dict[str, Any]:
    """The companion's mission: the world's (truth home bearings), endpoints, then --set."""
    mission = msgspec.to_builtins(world.mission.file)
    mission["mavlink"]["url"] = args.companion_url
    mission["mavlink"]["autopilot"] = args.autopilot
    mission["zenoh"].update({"mode": "peer", "connect": [f"tcp/127.0.0.1:{zenoh_port}"], "listen": []})
    for path, value in args.set:
        apply_set(mission, path, value)
    build_mission(mission, "mission (with --set)")  # raises ConfigError naming the key
    return dict(mission)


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
    c = p.add_argument_group("companion")
    c.add_argument("--mission", type=Path, default=None,
                   help="base mission (default configs/missions/default.yaml)")
    c.add_argument("--set", type=parse_set, action="append", default=[], metavar="KEY=VALUE",
                   help="override a mission key, e.g. control.damping=1.0 (YAML value; repeat)")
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
    if args.rate_hz <= 0 or args.noise_deg < 0 or args.latency_ms < 0 or not 0 <= args.dropout < 1:
        p.error("--rate-hz must be > 0, --noise-deg and --latency-ms >= 0, --dropout in [0, 1)")
    return args


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


class Phase:
    """Where the run is (reported with an error)."""

    def __init__(self) -> None:
        self.name = "set-up"

    def __call__(self, name: str) -> None:
        self.name = name
        log.info("--- %s", name)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out_dir: Path = args.out or REPO / "out" / "sitl" / f"{args.autopilot}-{stamp}"
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        world = build_scenario(args)
        zenoh_port = free_port(socket.SOCK_STREAM)
        mission = build_mission_raw(args, world, zenoh_port)
    except (ConfigError, ValueError, OSError) as exc:
        print(f"sitl_flight: {exc}", file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.INFO, format="[%(relativeCreated)7.0f ms] %(message)s",
                        handlers=[logging.StreamHandler(sys.stderr),
                                  logging.FileHandler(out_dir / "sitl_flight.log", mode="w")])
    args.mission_final = mission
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
            _fly(run, zenoh_port, stack, phase)
        # Everything is stopped and closed here; the records stay.
        phase("measure")
        summary, rec = measure(run)
        why = verdict(summary, world.file.arrival_radius_m)
        if run.interrupted:
            why.append("interrupted")
        summary["success"] = not why
        summary["not_done"] = why
        code = 130 if run.interrupted else 0 if not why else 1
        if rec is not None and args.plot is not None:
            from sim.lockstep.plot import plot_episode  # noqa: PLC0415

            plot_episode(world, rec.trace, summary["metrics"], args.plot,
                         f"{FLAVOURS[args.autopilot]['name']} (sitl_flight)")
            files["plot"] = str(args.plot)
        _save_samples(run, Path(files["samples"]))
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
    if "metrics" in summary:
        print_summary(summary, summary["not_done"])
    print(f"files: {out_dir}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(summary, indent=2, default=_plain) + "\n", encoding="utf-8")
    return code


def _plain(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def _fly(run: RunRecord, zenoh_port: int, stack: contextlib.ExitStack, phase: Phase) -> None:
    """Set up and fly; ``stack`` stops and closes everything, in reverse order, whatever happens."""
    from companion.io.zenoh_bus import ZenohBus  # noqa: PLC0415

    args, world, files = run.args, run.world, run.files
    flavour = args.autopilot
    urls = [args.gcs_url, args.companion_url] + ([args.truth_url] if flavour == "px4" else [])
    if args.launch:
        phase("launch the SITL")
        run_dir = args.runs_dir / f"sitl_flight-{flavour}-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"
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
    phase("connect")
    run.truth = truth = TruthStore(flavour)
    run.link = link = AutopilotLink(args.gcs_url, flavour, truth if flavour == "ardupilot" else None, 30.0,
                                    args.gcs_peer)
    stack.callback(link.close)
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
    bus.subscribe(str(args.mission_final["zenoh"]["status_key"]), statuses.decode)
    cam = world.camera
    camera = Camera(CameraParams(fov_rad=math.radians(cam.fov_deg), rate_hz=cam.rate_hz,
                                 noise_rad=math.radians(cam.noise_deg), dropout=cam.dropout,
                                 latency_s=cam.latency_ms / 1000.0, false_rate=0.0),
                    world.landmark_ids, world.landmarks_m, np.random.default_rng(args.seed))
    key = str(args.mission_final["zenoh"]["bearings_key"])
    feed = CameraFeed(camera, truth, lambda payload: bus.put(key, payload), cam.latency_ms / 1000.0)
    stack.callback(feed.close)
    run.camera = feed
    companion = CompanionProcess(Path(files["mission"]), Path(files["flight_log"]),
                                 Path(files["companion_stderr"]))
    run.companion = companion
    run.fly_started_s = companion.started_s

    def stop_companion() -> None:
        run.companion_exit = companion.stop()

    stack.callback(stop_companion)
    phase("hand control to the companion")
    pilot.engage(statuses, companion)
    phase("homing")
    try:
        _watch(run, companion)
    except KeyboardInterrupt:
        run.interrupted = True
        run.homing_end_s = run.homing_end_s or time.time()
        run.end_reason = run.end_reason or "interrupted"
        log.error("interrupted: stopping the companion and the SITL, then measuring what was flown")
    stop_companion()
    run.load_average["end"] = [round(x, 2) for x in os.getloadavg()]
    cpu0, wall0 = run.cpu_start
    run.cpu_percent = round(100.0 * (time.process_time() - cpu0) / max(1e-9, time.monotonic() - wall0), 1)
    if run.companion_exit is not None and run.homing_end_s is None:
        run.homing_end_s = time.time()


def _watch(run: RunRecord, companion: CompanionProcess) -> None:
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
            print(("\r" if tty else "") + _progress(run, now - (t0 if t0 is not None else engaged)),
                  end="" if tty else "\n", file=sys.stderr, flush=True)
        time.sleep(0.05)


def _progress(run: RunRecord, t_rel: float) -> str:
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


def _save_samples(run: RunRecord, path: Path) -> None:
    """The raw streams (truth NED, LOCAL_POSITION_NED, statuses, modes) for later analysis."""
    if run.truth.projection is None or run.link is None:
        return
    t, pos, vel = run.truth.arrays()
    data = {"columns": {"truth": "t_unix, x, y, z, vx, vy, vz (NED about the origin)",
                        "local_position_ned": "t_unix received, x, y, z, vx, vy, vz"},
            "truth": np.column_stack([t, pos, vel]).round(4).tolist(),
            "local_position_ned": run.link.lpn_arrays().round(4).tolist(),
            "status": [{"t": tt, "state": s.state, "angle_to_home_deg": s.angle_to_home_deg,
                        "delta_min": s.delta_min, "accel_cmd": list(s.accel_cmd_ned_m_s2),
                        "declared": bool(s.extra.get("declared"))}
                       for tt, s in run.statuses.snapshot()],
            "modes": [list(x) for x in run.link_modes()],
            "origin": run.truth.projection.describe() if run.truth.projection else None}
    with gzip.open(path, "wt", encoding="utf-8") as fh:
        json.dump(data, fh, separators=(",", ":"))


if __name__ == "__main__":
    sys.exit(main())
