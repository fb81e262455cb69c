"""The demo's pilot: a ground-station link that selects the companion's mode when a pilot would.

On PX4 a vehicle cannot sit in OFFBOARD without a setpoint stream, so it waits in Hold and
the pilot selects OFFBOARD once the companion streams (as done against PX4 SITL, docs/sitl.md;
QGroundControl sends MAV_CMD_DO_SET_MODE). :class:`DemoPilot` does that for
``homing demo``: over its own MAVLink endpoint of the simulator (``homing sim --gcs``), on
PX4 only, it asks for OFFBOARD at most once a second while the companion says WAIT_MODE and
the autopilot is in Hold (:data:`ENGAGE_FROM`): the start (after the hand-over the companion
is DONE, not waiting). After a lost link PX4 comes back to OFFBOARD by itself once the
setpoints resume (its offboard-loss fallback clears, the pilot's intended mode is still
OFFBOARD), so the pilot has nothing to do there. It never takes the vehicle out of a mode a
pilot chose (POSCTL, LOITER, ...): that is the pilot's take-over, which the companion must
respect. On ArduPilot the demo's vehicle starts in GUIDED and the pilot does nothing.

Sans-IO apart from the one UDP socket on 127.0.0.1 (the simulator's ``udpout`` sends to it;
replies go to the sender's address).
"""

from __future__ import annotations

import contextlib
import math
import socket
import time

from companion.protocol import mavlink_events as ev
from companion.protocol.mavlink_codec import MavlinkCodec, SigningConfig

ENGAGE_FROM = {"AUTO_LOITER"}
"""PX4 modes the demo's pilot takes the vehicle out of, into OFFBOARD."""

RETRY_S = 1.0


class DemoPilot:
    """A ground station on ``127.0.0.1:port`` that engages the companion (module docstring).

    Parameters
    ----------
    port
        The UDP port the simulator's ``--gcs udpout:127.0.0.1:PORT`` sends to.
    flavour
        ``ardupilot`` or ``px4``: which mode is the control mode.
    signing_key
        MAVLink 2 signing key (``homing demo --secure``), or None: unsigned.
    """

    def __init__(self, port: int, flavour: ev.Flavour, signing_key: bytes | None = None) -> None:
        self.flavour = flavour
        self.control_mode = ev.intent_mode(flavour, "control")
        self.codec = MavlinkCodec(255, 190, SigningConfig(signing_key, time.time())
                                  if signing_key is not None else None)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.setblocking(False)
        self.peer: tuple[str, int] | None = None
        self.mode: str | None = None
        self.requests = 0
        self._next_request_s = -math.inf

    def poll(self) -> None:
        """Read what the autopilot sent (its heartbeat says the mode)."""
        while True:
            try:
                data, addr = self.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                return
            self.peer = addr
            self.codec.receive_data(data, frame_boundary=True)
            for event in self.codec.events():
                if isinstance(event, ev.AutopilotHeartbeat) and event.component_id == 1:
                    self.mode = event.mode

    def step(self, now_s: float, companion_state: str | None) -> None:
        """Engage the companion if it waits and the autopilot is in a mode the pilot leaves."""
        self.poll()
        if self.flavour != "px4" or companion_state != "WAIT_MODE" or \
                self.mode not in ENGAGE_FROM or self.peer is None:
            return
        if now_s < self._next_request_s:
            return
        self._next_request_s = now_s + RETRY_S
        frame = self.codec.set_mode(1, 1, self.flavour, self.control_mode)
        with contextlib.suppress(OSError):
            self.sock.sendto(frame, self.peer)
            self.requests += 1

    def close(self) -> None:
        self.sock.close()
