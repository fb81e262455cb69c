"""The companion's link notices an autopilot reboot however short its silence.

A rebooted autopilot forgets the LOCAL_POSITION_NED interval the link asked for and falls back
to its default stream (the mock: 4 Hz, which is still 'fresh' for the link's 0.5 s staleness
rule): only the boot time going back tells the link to ask again.
"""

from __future__ import annotations

from companion.config import MavlinkConfig
from companion.io.mavlink_link import MavlinkLink
from companion.protocol import mavlink_events as ev
from sim.autopilot.mock import MockAutopilot
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS
from tests.unit.io.test_mavlink_link import DT, AutopilotWire


def test_a_short_reboot_is_seen_and_the_velocity_stream_asked_for_again() -> None:
    world = load_world(CONFIGS / "worlds" / "default.yaml", overrides={
        "faults": [{"kind": "reboot", "at_s": 3.0, "duration_s": 1.0}],
        "autopilot": {"boot_mode_reset_s": None}})
    ap = MockAutopilot(world, links=1, start_unix_s=1.765e9)
    wire = AutopilotWire(ap)
    link = MavlinkLink(MavlinkConfig(), transport=wire)
    now = 100.0
    received: list[float] = []
    for _ in range(round(8.0 / DT)):
        ap.step(DT)
        now += DT
        before = link.velocity_age_s(now)
        link.poll(now)
        if link.velocity_age_s(now) < before:
            received.append(ap.t_s)
    early = [t for t in received if 1.0 <= t < 3.0]
    late = [t for t in received if 6.0 <= t < 8.0]
    assert len(early) >= 40  # 25 Hz asked at the start
    assert link.autopilot_alive(now)  # the 1 s gap never lost the link (3 s timeout)
    assert len(late) >= 40  # asked again after the reboot, not the default 4 Hz (8 in 2 s)
    assert link.reboots == 1
    asks = [e for _, e in wire.sent if isinstance(e, ev.CommandLong) and e.command == 511]
    assert len(asks) >= 2
