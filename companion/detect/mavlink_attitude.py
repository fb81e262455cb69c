"""The detector's own MAVLink endpoint: gimbal and vehicle attitude in, with receive times.

``homing detect`` talks to the autopilot on a second endpoint (a second autopilot port,
``homing sim --gcs URL``, or a MAVLink router such as mavlink-router), never on the
companion's: each endpoint is its own MAVLink channel. It sends a HEARTBEAT at 1 Hz
as a camera (MAV_TYPE_CAMERA, component MAV_COMP_ID_CAMERA 100), and once the
autopilot's heartbeat is seen asks it (MAV_CMD_SET_MESSAGE_INTERVAL) for
GIMBAL_DEVICE_ATTITUDE_STATUS and ATTITUDE at ``request_hz``; again every 2 s while the
gimbal stream runs at under half that rate (a request can be lost, and an autopilot that
rebooted has forgotten; a stock ArduCopter link streams the gimbal at a few hertz).

:class:`AttitudeCodec` is the project's sans-IO codec plus two decodings this node needs
and the companion does not: the gimbal status with its whole quaternion, flags and
``delta_yaw``, and ATTITUDE. A daemon thread reads the socket (select, 5 ms), stamps
each message with the wall clock on receipt and feeds the pure
:class:`~companion.detect.attitude.AttitudeEstimator` under a lock.
"""

from __future__ import annotations

import contextlib
import logging
import math
import select
import threading
import time
from collections import deque
from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.detect.attitude import AttitudeEstimator, GimbalStatus, VehicleAttitude
from companion.detect.geometry import quat_from_euler
from companion.io.mavlink_transport import Transport, open_transport
from companion.protocol import mavlink_events as ev
from companion.protocol.mavlink_codec import MavlinkCodec, SigningConfig

log = logging.getLogger(__name__)

COMPONENT_ID = 100  # MAV_COMP_ID_CAMERA
RETRY_S = 2.0
RATE_WINDOW_S = 1.0


class AttitudeCodec(MavlinkCodec):
    """:class:`MavlinkCodec` that also yields :class:`GimbalStatus` and :class:`VehicleAttitude`."""

    def _to_event(self, msg: mav.MAVLink_message) -> ev.Event | None:
        kind = msg.get_type()
        if kind == "GIMBAL_DEVICE_ATTITUDE_STATUS":
            q = np.asarray(msg.q, dtype=np.float64)
            n = float(np.linalg.norm(q))
            if q.shape != (4,) or not np.all(np.isfinite(q)) or not 0.5 < n < 1.5:
                raise ValueError(f"gimbal quaternion {list(msg.q)} is not a rotation")
            delta = float(getattr(msg, "delta_yaw", math.nan))
            return GimbalStatus(boot_s=msg.time_boot_ms / 1000.0, q=q / n, flags=int(msg.flags),
                                delta_yaw_rad=delta)  # type: ignore[return-value]
        if kind == "ATTITUDE":
            angles = (float(msg.roll), float(msg.pitch), float(msg.yaw))
            if not all(math.isfinite(a) for a in angles):
                raise ValueError("ATTITUDE with non-finite angles")
            return VehicleAttitude(boot_s=msg.time_boot_ms / 1000.0,  # type: ignore[return-value]
                                   q_ned_body=quat_from_euler(*angles))
        return super()._to_event(msg)


class MavlinkAttitudeLink:
    """The endpoint thread (see the module docstring).

    Parameters
    ----------
    url
        pymavlink-style URL (:func:`companion.io.mavlink_transport.open_transport`).
    estimator
        Fed under ``lock``.
    lock
        Shared with the reader of the estimator.
    request_hz
        Rate asked for both streams.
    signing_key
        MAVLink 2 signing key (32 bytes), or None: unsigned.
    clock
        Receive-time clock (UNIX s; the capture stamps share it).
    """

    def __init__(self, url: str, estimator: AttitudeEstimator, lock: threading.Lock,
                 request_hz: float = 50.0, clock: Callable[[], float] = time.time,
                 system_id: int = 1, signing_key: bytes | None = None) -> None:
        self.url = url
        self.estimator = estimator
        self.lock = lock
        self.request_hz = request_hz
        self._clock = clock
        # Signed both ways where the autopilot signs (camera file attitude.signing_key_file):
        # its requests are then taken, and unsigned frames on this link are ignored.
        self.codec = AttitudeCodec(system_id, COMPONENT_ID, SigningConfig(signing_key, clock())
                                   if signing_key is not None else None)
        self.transport: Transport = open_transport(url)
        self.autopilot: tuple[int, int] | None = None
        self._stop = threading.Event()
        self._gimbal_monos: deque[float] = deque()
        self._next_request_mono = 0.0
        self.acks: dict[int, int] = {}
        """The last MAV_RESULT of each command this link sent."""
        self._next_heartbeat_mono = 0.0
        self.requests_sent = 0
        self._thread = threading.Thread(target=self._run, name="detect-mavlink", daemon=True)
        self._thread.start()

    def _wait(self, timeout_s: float) -> None:
        sock = getattr(self.transport, "sock", None)
        if sock is not None:
            with contextlib.suppress(OSError, ValueError):
                select.select([sock], [], [], timeout_s)
                return
        time.sleep(timeout_s)

    def _run(self) -> None:
        while not self._stop.is_set():
            self._wait(0.005)
            mono = time.monotonic()
            for data in self.transport.recv(mono):
                received = self._clock()
                self.codec.receive_data(data, frame_boundary=self.transport.datagram)
                for event in self.codec.events():
                    self._handle(event, received, mono)
            self._housekeeping(mono)

    def _handle(self, event: object, received: float, mono: float) -> None:
        if isinstance(event, GimbalStatus):
            with self.lock:
                self.estimator.on_gimbal(event, received)
            self._gimbal_monos.append(mono)
        elif isinstance(event, VehicleAttitude):
            with self.lock:
                self.estimator.on_vehicle(event, received)
        elif isinstance(event, ev.CommandAck):
            if event.result != mav.MAV_RESULT_ACCEPTED and event.command not in self.acks:
                log.warning("the autopilot refused command %d (MAV_RESULT %d): the attitude "
                            "stream stays at its default rate", event.command, event.result)
            self.acks[event.command] = event.result
        elif isinstance(event, ev.AutopilotHeartbeat) and self.autopilot is None:
            self.autopilot = (event.system_id, event.component_id)
            self.codec.system_id = event.system_id
            self._next_request_mono = mono

    def _housekeeping(self, mono: float) -> None:
        if mono >= self._next_heartbeat_mono:
            self._next_heartbeat_mono = mono + 1.0
            self.transport.send(self.codec.heartbeat(mav.MAV_TYPE_CAMERA, mav.MAV_AUTOPILOT_INVALID,
                                                     0, 0, mav.MAV_STATE_ACTIVE), mono)
        while self._gimbal_monos and self._gimbal_monos[0] < mono - RATE_WINDOW_S:
            self._gimbal_monos.popleft()
        slow = len(self._gimbal_monos) < 0.5 * self.request_hz * RATE_WINDOW_S
        if self.autopilot is not None and slow and mono >= self._next_request_mono:
            self._next_request_mono = mono + RETRY_S
            sysid, compid = self.autopilot
            for msg_id in (mav.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS,
                           mav.MAVLINK_MSG_ID_ATTITUDE):
                self.transport.send(self.codec.set_message_interval(
                    sysid, compid, msg_id, 1.0 / self.request_hz), mono)
            self.requests_sent += 1

    def close(self) -> None:
        """Stop the thread and close the endpoint (idempotent)."""
        self._stop.set()
        self._thread.join(2.0)
        self.transport.close()
