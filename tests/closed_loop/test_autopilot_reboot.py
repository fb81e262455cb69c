"""The autopilot reboots in flight: the companion holds safely and homes again once the pilot
re-engages GUIDED.

In one process on one simulated clock: the real companion loop (companion.app.Companion)
and its real MAVLink link, over a byte pipe, to the mock autopilot with a world ``reboot``
fault (5 s of silence, then a fresh boot in STABILIZE, GUIDED refused until the estimator is
ready); bearings from the true position (noise-free) at 30 Hz; a pilot who asks for GUIDED
once a second while the autopilot is not in it. The oracle is what the mock received and
the truth.
"""

from __future__ import annotations

import numpy as np

from companion.app import Companion
from companion.config import MavlinkConfig
from companion.core.measurement import bearings_from
from companion.core.types import BearingFrame, Detection
from companion.io.mavlink_link import MavlinkLink
from companion.protocol import mavlink_events as ev
from companion.protocol.mavlink_codec import MavlinkCodec
from sim.autopilot.mock import MockAutopilot
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS
from tests.unit.io.test_mavlink_link import AutopilotWire
from tests.unit.test_app import FakeBus

REBOOT_AT_S, GAP_S, EKF_S = 4.0, 5.0, 3.0
START = [4.0, 3.0, -13.0]  # 5 m from home: the homing after the reboot ends within the test


class Clock:
    def __init__(self) -> None:
        self.t = 1.765e9

    def __call__(self) -> float:
        return self.t


def test_the_companion_holds_through_a_reboot_and_homes_after_the_pilot_reengages() -> None:
    world = load_world(CONFIGS / "worlds" / "default.yaml", overrides={
        "start": START, "start_velocity": [0, 0, 0],
        "faults": [{"kind": "reboot", "at_s": REBOOT_AT_S, "duration_s": GAP_S}],
        "autopilot": {"ekf_ready_s": EKF_S, "boot_mode_reset_s": None}})
    ap = MockAutopilot(world, links=2, start_unix_s=1.765e9)
    wire = AutopilotWire(ap)
    clock = Clock()
    link = MavlinkLink(MavlinkConfig(), transport=wire)
    app = Companion(world.mission, link, FakeBus(), mono=clock, wall=clock)
    gcs = MavlinkCodec(255, 190)  # the pilot, on the autopilot's second link
    ids = world.landmark_ids
    taken: list[tuple[float, int, str]] = []  # (t, setpoints taken so far, mode)
    states: list[tuple[float, str]] = []
    next_frame = next_pilot = 0.0
    booted_at: float | None = None
    for _ in range(int(40.0 / 0.02)):
        for _ in range(4):
            ap.step(0.005)
            wire.back += ap.drain()[0]  # the companion's link reads them; the pilot's: nothing
        clock.t += 0.02
        t = ap.t_s
        if t >= next_frame:
            next_frame = t + 1.0 / 30.0
            u = bearings_from(ap.state.position_m, world.landmarks_m)
            app.ingest(BearingFrame(clock.t, tuple(Detection(i, b)
                                                   for i, b in zip(ids, u, strict=True))))
        d = app.step(new_frame=True)
        states.append((t, d.state.value))
        if ap.reboots and booted_at is None:
            booted_at = t
        if booted_at is not None and ap.mode != "GUIDED" and t >= next_pilot:
            next_pilot = t + 1.0
            ap.receive(1, gcs.set_mode(1, 1, "ardupilot", "GUIDED"))
        taken.append((t, ap.counters.setpoints_taken, ap.mode))
        if app.declared and booted_at is not None and d.state.value in ("ARRIVED", "DONE"):
            break
    assert booted_at is not None and abs(booted_at - (REBOOT_AT_S + GAP_S)) < 0.05
    # While silent: the companion saw the heartbeat stop and went quiet (stop setpoints until
    # timeouts.autopilot_s, none after), then waited in WAIT_MODE on the rebooted autopilot.
    lost_by = REBOOT_AT_S + world.mission.timeouts.autopilot_s + 1.5  # last heartbeat <= 1 s early
    assert any(s == "WAIT_LINK" for t, s in states if REBOOT_AT_S < t < booted_at)
    t0 = 1.765e9  # the companion's clock when the autopilot's was 0
    sent = [t - t0 for t, e in wire.sent if isinstance(e, ev.SetPositionTarget)]
    guided_again = next(t for t, _, mode in taken if t > booted_at and mode == "GUIDED")
    assert guided_again >= booted_at + EKF_S - 0.05  # GUIDED refused until the EKF was ready
    # Nothing was sent to the rebooted autopilot before the pilot re-engaged GUIDED: no
    # setpoint on the wire from the link's loss until then, and none that the autopilot
    # dropped for the mode (it counts them).
    assert [t for t in sent if lost_by < t < guided_again] == []
    assert any(t < REBOOT_AT_S for t in sent) and any(t > guided_again for t in sent)
    assert ap.counters.setpoints_dropped_mode == 0
    # And it homed again: declared arrival, and the truth says home.
    assert app.declared
    assert float(np.linalg.norm(ap.state.position_m - world.home_m)) < 0.3
