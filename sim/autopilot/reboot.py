"""The world's ``reboot`` and ``reposition`` faults of the mock autopilot.

``reboot`` (``at_s``, ``duration_s``): the autopilot restarts in flight. For ``duration_s``
it is silent (no heartbeat, no telemetry) and deaf (what arrives is dropped, as by a board
that is booting); then it comes back as a freshly booted ArduCopter / PX4 does:

- every link's MAVLink state is new: sequence numbers from 0, signing timestamps anew, the
  message intervals a client asked for forgotten (back to the stream defaults; ArduPilot
  keeps only its SRn_ parameters, a MAV_CMD_SET_MESSAGE_INTERVAL does not survive a
  reboot), ``time_boot_ms`` from 0;
- the mode is the boot mode (ArduCopter STABILIZE, PX4 POSCTL; the pilot's intended mode
  too), so an earlier GUIDED / OFFBOARD is gone;
- the estimator is not ready for ``autopilot.ekf_ready_s``: arming is refused and, on
  ArduPilot, GUIDED is refused ("Flight mode change failed": ``ArduCopter/mode.cpp``
  ``Copter::set_mode`` fails when the new mode's ``init`` does, and ``ModeGuided::init``
  needs ``copter.position_ok()`` while armed), so the pilot's take-back succeeds only once
  the EKF has a position again.

The simulated vehicle keeps hovering where it was and stays armed (a real copter whose
flight controller restarts in the air falls: the fault tests what the companion does with a
link that goes silent and comes back as a different boot, not the airframe).

``reposition`` (``at_s``, ``position``): the vehicle is put at rest at ``position`` with the
camera aimed at the landmarks, holding there: a stand-in for a pilot flying it back to a
start between two homing runs (the soak's cycles, bench/soak.py).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np

from companion.protocol.mavlink_codec import MavlinkCodec, SigningConfig
from sim.autopilot.gimbal import Gimbal
from sim.autopilot.guidance import Target
from sim.autopilot.streams import DEFAULT_INTERVALS_S, PX4_INTERVALS_S, StreamTable
from sim.lockstep.vehicle import VehicleState

if TYPE_CHECKING:
    from sim.lockstep.world import Fault, World


class _Ids(Protocol):
    @property
    def system_id(self) -> int: ...

    @property
    def component_id(self) -> int: ...


class _Link(Protocol):
    codec: MavlinkCodec
    streams: StreamTable
    outbox: list[bytes]


class MockAutopilot(Protocol):
    """What a reboot reads and resets of the autopilot (:class:`sim.autopilot.mock.MockAutopilot`;
    a protocol, so that this module does not import the mock that imports it)."""

    t_s: float
    state: VehicleState
    gimbal: Gimbal
    target: Target
    boot_s: float
    start_unix_s: float
    mode: str
    intended_mode: str
    stream_started_s: float | None
    last_setpoint_s: float | None
    reboots: int
    _fault_active: set[int]
    _next_heartbeat_s: float

    @property
    def world(self) -> World: ...

    @property
    def signing_key(self) -> bytes | None: ...

    @property
    def flavour(self) -> str: ...

    @property
    def params(self) -> _Ids: ...

    @property
    def links(self) -> Sequence[_Link]: ...

BOOT_MODES = {"ardupilot": "STABILIZE", "px4": "POSCTL"}
"""The mode a rebooted autopilot comes back in."""


def rebooting(ap: MockAutopilot) -> bool:
    """True while a ``reboot`` fault's silence lasts (until :func:`boot` has run)."""
    return any(f.kind == "reboot" and (f.at_s <= ap.t_s < f.at_s + f.duration_s
                                       or idx in ap._fault_active)
               for idx, f in enumerate(ap.world.file.faults))


def apply(ap: MockAutopilot, idx: int, fault: Fault) -> None:
    """Start or end fault ``idx`` (``reboot`` or ``reposition``) at the autopilot's time."""
    if fault.kind == "reposition":
        if fault.at_s <= ap.t_s and idx not in ap._fault_active:
            ap._fault_active.add(idx)
            assert fault.position is not None  # checked by the world's loader
            position = np.asarray(fault.position, dtype=np.float64)
            ap.state = VehicleState.at_rest(position, None)
            ap.gimbal = Gimbal.aimed_at(position, ap.world.landmarks_m)
            ap.target = Target.hold(ap.t_s)
        return
    active = fault.at_s <= ap.t_s < fault.at_s + fault.duration_s
    if active and idx not in ap._fault_active:
        ap._fault_active.add(idx)
        ap.target = Target.hold(ap.t_s)  # the vehicle hovers while the board boots
    elif not active and idx in ap._fault_active:
        ap._fault_active.discard(idx)
        boot(ap)


def boot(ap: MockAutopilot) -> None:
    """Come back from a reboot: new link state, boot mode, the estimator starting over."""
    ap.boot_s = ap.t_s
    key = ap.signing_key
    defaults = PX4_INTERVALS_S if ap.flavour == "px4" else DEFAULT_INTERVALS_S
    for ep in ap.links:
        ep.codec = MavlinkCodec(ap.params.system_id, ap.params.component_id,
                                SigningConfig(key, ap.start_unix_s + ap.t_s)
                                if key is not None else None)
        ep.streams = StreamTable(dict(defaults))
        ep.outbox = []
    ap.mode = ap.intended_mode = BOOT_MODES[ap.flavour]
    ap.target = Target.hold(ap.t_s)
    ap.stream_started_s = ap.last_setpoint_s = None
    ap._next_heartbeat_s = ap.t_s
    ap.reboots += 1
