"""The pilot's MAVLink links to the SITL: the GCS link and PX4 SIH's truth link (pymavlink).

Plain pymavlink (``mavutil``) on 127.0.0.1, as a ground station uses it: a reader thread per
link keeps the autopilot's state and every sample, sends are serialised by a lock. The GCS
link sends a ground station's HEARTBEAT at 1 Hz and records every mode change (HEARTBEAT),
LOCAL_POSITION_NED, COMMAND_ACK and STATUSTEXT; on ArduCopter SITL it also carries the truth
(SIM_STATE). PX4 SIH sends its truth (HIL_STATE_QUATERNION) on a separate display link.

A ``udpin:`` link can be connect()ed to one peer (``--gcs-peer``, ``--truth-peer``), so the
kernel drops datagrams from anybody else: without that, any program sending to the
well-known port (a mock autopilot's default ``udpout:127.0.0.1:14550``) is read as a second
system 1, and pymavlink's udpin writes every command to every sender it has heard.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bench.sitl.errors import SetupError
from bench.sitl.truth import TruthStore
from companion.errors import LocalProtocolError
from companion.protocol.mavlink_encoders import set_mode_params
from companion.protocol.mavlink_events import mode_name_for

log = logging.getLogger("sitl_flight")

POSITION_ONLY_MASK = 3576
"""SET_POSITION_TARGET_LOCAL_NED type_mask: position used; velocity, acceleration, yaw, yaw rate ignored."""
RC_IGNORE = 65535
"""RC_CHANNELS_OVERRIDE: UINT16_MAX leaves a channel as it is."""


def msg_id(name: str) -> int:
    """The MAVLink message id of ``name`` (``SIM_STATE`` -> 108), from the dialect."""
    return int(getattr(mavlink, f"MAVLINK_MSG_ID_{name}"))


def _connect(url: str, source_component: int, timeout_s: float,
             peer: tuple[str, int] | None = None) -> Any:
    """A pymavlink connection, retried while a TCP port is not listening yet.

    ``peer``: for a ``udpin:`` URL, the only sender to accept (module docstring).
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


@dataclass
class LinkState:
    """What the autopilot last said: mode, arming, GPS, EKF, altitudes, landed state, home."""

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


class _Reader:
    """A pymavlink connection read by a daemon thread (:meth:`_run`) until :meth:`close`."""

    conn: Any

    def _start(self, name: str) -> None:
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        raise NotImplementedError

    def close(self) -> None:
        """Stop the reader thread, then close the connection."""
        self._stop.set()
        self._thread.join(2.0)
        with contextlib.suppress(OSError):
            self.conn.close()


class AutopilotLink(_Reader):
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
        self.boot_unix_s: float | None = None
        """The autopilot's boot in UNIX s: the earliest receive time minus ``time_boot_ms`` of
        LOCAL_POSITION_NED (its clock is the simulator's: PX4 SIH steps in real time)."""
        self.statustexts: deque[tuple[float, str]] = deque(maxlen=200)
        self.counts: dict[str, int] = {}
        self.taps: dict[str, Callable[[Any, float], None]] = {}
        """Message type -> a callback (message, receive UNIX s) run on the reader thread for
        types this link does not keep itself (``--mount servo``: the servo outputs)."""
        self._acks: list[tuple[float, int, int]] = []
        self._text_chunks = ""
        self._lock = threading.Lock()
        self._send_lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self._start("gcs-link")

    # -- receiving
    def _run(self) -> None:
        next_heartbeat = 0.0
        while not self._stop.is_set():
            if time.monotonic() >= next_heartbeat:
                # A ground station's HEARTBEAT at 1 Hz (MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID).
                next_heartbeat = time.monotonic() + 1.0
                with contextlib.suppress(OSError):
                    self.send(lambda mav: mav.heartbeat_send(
                        mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0))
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
            if (msg.get_srcSystem() != 1 or src_comp != 1
                    or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID):
                return  # the companion's heartbeat, routed by ArduPilot between its ports
            name = mode_name_for(self.flavour, int(msg.custom_mode))  # type: ignore[arg-type]
            armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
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
                boot = now - float(msg.time_boot_ms) / 1000.0
                self.boot_unix_s = boot if self.boot_unix_s is None else min(self.boot_unix_s, boot)
        elif kind == "SIM_STATE" and self.truth is not None:
            self.truth.add(now, int(msg.lat_int), int(msg.lon_int), float(msg.alt),
                           (float(msg.vn), float(msg.ve), float(msg.vd)),
                           (float(msg.q1), float(msg.q2), float(msg.q3), float(msg.q4)))
        elif kind == "COMMAND_ACK":
            with self._cond:
                self._acks.append((now, int(msg.command), int(msg.result)))
                self._cond.notify_all()
        elif kind == "STATUSTEXT":
            self._on_text(msg, now)
        elif kind in self.taps:
            self.taps[kind](msg, now)
        else:
            self._on_state(kind, msg)

    def _on_text(self, msg: Any, now: float) -> None:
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

    def _on_state(self, kind: str, msg: Any) -> None:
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
        """A copy of the autopilot's state as last reported."""
        with self._lock:
            return LinkState(**vars(self.state))

    def alive(self, within_s: float = 3.0) -> bool:
        """Whether the autopilot's HEARTBEAT came within the last ``within_s``."""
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
        """Call ``fn`` with the connection's pymavlink MAVLink object, one sender at a time."""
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
        ident = msg_id(name)
        interval = 1e6 / rate_hz if rate_hz > 0 else -1
        self.send(lambda mav: mav.command_long_send(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                    ident, interval, 0, 0, 0, 0, 0))

    def request_message(self, name: str) -> None:
        """MAV_CMD_REQUEST_MESSAGE: ``name`` once."""
        ident = msg_id(name)
        self.send(lambda mav: mav.command_long_send(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                                    ident, 0, 0, 0, 0, 0, 0))

    def set_mode(self, name: str) -> None:
        """MAV_CMD_DO_SET_MODE with the flavour's custom mode (the codec's table)."""
        try:
            params = set_mode_params(self.flavour, name)  # type: ignore[arg-type]
        except LocalProtocolError as exc:
            raise SetupError(f"no custom mode named {name!r} for {self.flavour}") from exc
        self.command(mavlink.MAV_CMD_DO_SET_MODE, *params, timeout_s=0.5)

    def ensure_mode(self, name: str, timeout_s: float) -> None:
        """Set ``name`` and re-send every second until the HEARTBEAT reports it."""
        self.wait_for(f"switch to {name}", lambda s: s.mode == name, timeout_s,
                      poke=lambda: self.set_mode(name))

    def position_target(self, ned_m: np.ndarray) -> None:
        """SET_POSITION_TARGET_LOCAL_NED: a position setpoint in the autopilot's local frame."""
        x, y, z = (float(c) for c in ned_m)
        self.send(lambda mav: mav.set_position_target_local_ned_send(
            0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, POSITION_ONLY_MASK, x, y, z, 0, 0, 0, 0, 0, 0, 0, 0))

    def rc_centre(self) -> None:
        """RC_CHANNELS_OVERRIDE: roll, pitch, throttle, yaw centred; other channels untouched."""
        self.send(lambda mav: mav.rc_channels_override_send(
            1, 1, 1500, 1500, 1500, 1500, RC_IGNORE, RC_IGNORE, RC_IGNORE, RC_IGNORE))

    def lpn_arrays(self) -> np.ndarray:
        """Every LOCAL_POSITION_NED so far: rows of (receive UNIX s, x, y, z, vx, vy, vz)."""
        with self._lock:
            return np.asarray(self.lpn, dtype=np.float64).reshape(-1, 7)


class Px4TruthLink(_Reader):
    """HIL_STATE_QUATERNION from PX4 SIH's display link into a :class:`TruthStore`."""

    def __init__(self, url: str, truth: TruthStore, rate_hz: float,
                 peer: tuple[str, int] | None = None) -> None:
        self.truth = truth
        self.rate_hz = rate_hz
        self.conn = _connect(url, 192, 10.0, peer)
        self._asked = 0.0
        self._asks = 0
        self._start("px4-truth")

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
                           (msg.vx / 100.0, msg.vy / 100.0, msg.vz / 100.0),
                           tuple(float(c) for c in msg.attitude_quaternion))
            if self._asks < 3 and now - self._asked > 5.0:
                # SET_MESSAGE_INTERVAL on the SIH link itself (the reply goes to our socket); asked
                # three times, 5 s apart, in case PX4 was not listening yet (25 Hz is its default).
                self._asked = now
                self._asks += 1
                with contextlib.suppress(OSError):
                    self.conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                    msg_id("HIL_STATE_QUATERNION"),
                                                    1e6 / self.rate_hz, 0, 0, 0, 0, 0)
                    # HIL_ACTUATOR_CONTROLS comes at 200 Hz on this link and is not read here.
                    self.conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                    msg_id("HIL_ACTUATOR_CONTROLS"), -1, 0, 0, 0, 0, 0)
