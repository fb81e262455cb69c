"""Where ``--engage-at-s`` hands over: ArduCopter's companion takes over at its first HOMING.

On ArduCopter the pilot leaves the vehicle in GUIDED, the companion's control mode, so ``homing
fly`` homes as soon as it runs; the bench must wait for the boot time before starting it and
read the hand-over from the first HOMING status (a wait after the start let the companion fly
and hand over to LOITER while the bench slept, with no RC override: the vehicle fell).
"""

from __future__ import annotations

import argparse
from types import SimpleNamespace
from typing import Any

from bench.sitl.companion import StatusLog
from bench.sitl.flight import took_over_boot_s
from bench.sitl.pilot import ArduPilotPilot, Px4Pilot
from companion.protocol.bearing_codec import StatusMessage


def _status(state: str) -> StatusMessage:
    return StatusMessage(stamp_s=0.0, state=state, visible=(), angle_to_home_deg=None, delta_min=None,
                         accel_cmd_ned_m_s2=(0.0, 0.0, 0.0), fov_margin_deg=None)


def test_the_hand_over_is_the_first_homing_on_the_boot_clock() -> None:
    log = StatusLog()
    log.items = [(1000.0, _status("WAIT_MODE")), (1001.0, _status("HOLD")), (1001.25, _status("HOMING")),
                 (1002.0, _status("HOLD")), (1003.0, _status("HOMING"))]
    assert took_over_boot_s(log, 900.0) == 101.25


def test_no_hand_over_without_homing_or_boot_clock() -> None:
    log = StatusLog()
    log.items = [(1000.0, _status("WAIT_MODE")), (1001.0, _status("HOLD"))]
    assert took_over_boot_s(log, 900.0) is None
    log.items.append((1002.0, _status("HOMING")))
    assert took_over_boot_s(log, None) is None


def test_only_ardupilot_flies_on_start() -> None:
    args = argparse.Namespace(rc_centre=True)
    link: Any = SimpleNamespace(flavour="ardupilot")
    assert ArduPilotPilot(link, None, args).flies_on_start  # type: ignore[arg-type]
    link = SimpleNamespace(flavour="px4")
    assert not Px4Pilot(link, None, args).flies_on_start  # type: ignore[arg-type]
