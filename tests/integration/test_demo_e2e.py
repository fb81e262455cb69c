"""End to end: `homing sim` and `homing fly` as real processes over loopback UDP and Zenoh.

Each test runs the networked demo (sim.demo.run_demo), which starts both
processes on free ports and stops both. Faults are injected into the running
simulator through the world (camera_off, occlude, link_cut, mode) and from
the test (garbage on the bearings key, random bytes to the companion's
MAVLink port). Assertions read the companion's own JSONL flight log (its
states, actions and landmarks in use) and the simulator's truth stream.
"""

from __future__ import annotations

import json
import os
import socket
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sim.demo import DemoPorts, Watcher, run_demo
from sim.lockstep.scenarios import random_starts
from sim.lockstep.world import load_world

WORLDS = Path(__file__).resolve().parents[2] / "configs" / "worlds"

pytestmark = pytest.mark.timeout(240)


def close_start(world_file: Path, seed: int = 0) -> list[float]:
    """An admissible start 5-6 m from home, so a flight takes ~20 s."""
    world = load_world(world_file)
    start = random_starts(world, 1, seed=seed, min_dist_m=5.0, max_dist_m=6.0)[0]
    return [float(x) for x in start]


def slow_mission(directory: Path, max_speed_m_s: float = 0.8) -> str:
    """The default mission with a low speed limit, for the fault flights: the law of the
    mission defaults homes a 5-6 m start in about 8 s, before the faults would begin; at
    this limit the flight spans them (a slow setting, not another law)."""
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "slow_mission.yaml"
    text = (WORLDS.parent / "missions" / "default.yaml").read_text()
    path.write_text(text.replace("  max_speed: 5.0", f"  max_speed: {max_speed_m_s}"))
    return str(path)


def far_start(world_file: Path, seed: int = 0) -> list[float]:
    """An admissible start 13-15 m from home (with :func:`slow_mission`: ~20 s of flight)."""
    world = load_world(world_file)
    start = random_starts(world, 1, seed=seed, min_dist_m=13.0, max_dist_m=15.0)[0]
    return [float(x) for x in start]


def read_log(path: Path) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    ticks, events = [], []
    for line in path.read_text().splitlines():
        rec = json.loads(line)
        (ticks if rec["kind"] == "tick" else events).append(rec)
    return ticks, events


def transitions(events: list[dict[str, Any]]) -> list[tuple[str, str, str]]:
    return [(e["from"], e["to"], e["reason"]) for e in events if e["event"] == "state"]


def fly(tmp_path: Path, world: str, overrides: dict[str, Any], hook: Any = None
        ) -> tuple[dict[str, Any], list[dict[str, Any]], list[dict[str, Any]]]:
    tmp_path.mkdir(parents=True, exist_ok=True)
    log = tmp_path / "flight.jsonl"
    try:
        m = run_demo(WORLDS / world, tmp_path, plot=tmp_path / "demo.png", log=log,
                     json_out=None, world_overrides=overrides, quiet=True, on_tick=hook)
    finally:
        if hook is not None and hasattr(hook, "close"):
            hook.close()
    m["plot_path"] = str(tmp_path / "demo.png")
    ticks, events = read_log(log)
    return m, ticks, events


def sim_t(m: dict[str, Any], unix: float) -> float:
    """Simulated time at a UNIX time, from the sim's truth stream (which carries both)."""
    log = m["watcher"].truth_log
    stamps = np.array([row[1] for row in log])
    times = np.array([row[0] for row in log])
    return float(np.interp(unix, stamps, times))


SHIPPED = ["default.yaml", "four_10m.yaml", "six.yaml"]

Flight = tuple[dict[str, Any], list[dict[str, Any]], list[dict[str, Any]]]


def fly_all(base: Path, jobs: dict[str, tuple[str, dict[str, Any], Any]]) -> dict[str, Flight]:
    """Fly several demos at once (each its own processes and ports): the suite stays short.

    A flight that raises is re-raised by the test that reads it.
    """
    out: dict[str, Any] = {}
    with ThreadPoolExecutor(max_workers=len(jobs)) as pool:
        futures = {name: pool.submit(fly, base / name, world, overrides, hook)
                   for name, (world, overrides, hook) in jobs.items()}
        for name, fut in futures.items():
            try:
                out[name] = fut.result()
            except Exception as exc:
                out[name] = exc
    return out


def flight(flights: dict[str, Any], name: str) -> Flight:
    got = flights[name]
    if isinstance(got, Exception):
        raise got
    result: Flight = got
    return result


@pytest.fixture(scope="module")
def shipped_flights(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    base = tmp_path_factory.mktemp("shipped")
    return fly_all(base, {w: (w, {"start": close_start(WORLDS / w)}, None) for w in SHIPPED})


@pytest.mark.parametrize("world", SHIPPED)
def test_demo_arrives_on_shipped_world(shipped_flights: dict[str, Any], world: str) -> None:
    m, ticks, events = flight(shipped_flights, world)
    tmp_path = Path(m["plot_path"]).parent
    assert m["arrived"], m
    assert m["companion_exit"] == 0
    assert m["fov_violations"] == 0
    assert m["declared_arrived"] and m["error_at_declaration_m"] <= 0.3
    assert ("HOMING", "ARRIVED", "arrived") in transitions(events)
    # Never ends on an acceleration: the last setpoints are stops (CONTRACT 6).
    sent = [t["action"] for t in ticks if t["action"] != "silent"]
    assert sent[-1] == "stop"
    assert (tmp_path / "demo.png").stat().st_size > 10_000


CAMERA_FAULTS = [{"kind": "camera_off", "at_s": 9.0, "duration_s": 2.0},
                 {"kind": "occlude", "landmark": "A", "at_s": 14.0, "duration_s": 5.0}]
# The mock's heartbeat goes out about every whole second of sim time (sim.autopilot.mock), so a
# cut over [9, 11) took the 9 s and 10 s beats: a 3 s gap, exactly timeouts.autopilot_s, which a
# loaded machine's scheduling pushed over now and then. Over [9.3, 10.8) it takes one beat: a 2 s
# gap with a second of margin, still a cut the companion must ride out without WAIT_LINK.
LINK_FAULTS = [{"kind": "link_cut", "at_s": 9.3, "duration_s": 1.5},
               {"kind": "mode", "mode": "LOITER", "at_s": 14.0, "duration_s": 3.0}]


@pytest.fixture(scope="module")
def fault_flights(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    base = tmp_path_factory.mktemp("faults")
    world = WORLDS / "default.yaml"
    garbage = Garbage(world)
    flights = fly_all(base, {
        "kilometre": ("default.yaml", {"start": close_start(world, 1), "vehicle": {
            "position_report_offset_m": [1000.0, -1000.0, 0.0]}}, None),
        "camera": ("default.yaml", {"start": far_start(world, 2), "faults": CAMERA_FAULTS,
                                    "mission": slow_mission(base)}, garbage),
        "link": ("default.yaml", {"start": far_start(world, 3), "faults": LINK_FAULTS,
                                  "mission": slow_mission(base)}, None),
    })
    flights["garbage_sent"] = garbage.sent
    return flights


def test_demo_bearing_only_with_positions_off_by_a_kilometre(fault_flights: dict[str, Any]) -> None:
    m, _, _ = flight(fault_flights, "kilometre")
    assert m["arrived"] and m["final_error_m"] <= 0.3
    assert m["fov_violations"] == 0


class Garbage:
    """From sim t = 6 s to 20 s: junk on the bearings key and random datagrams to the companion."""

    def __init__(self, world_file: Path) -> None:
        self.key = load_world(world_file).mission.zenoh.bearings_key
        self.bus: Any = None
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.next_t = 6.0
        self.sent = 0
        self.rng = np.random.default_rng(5)

    def __call__(self, watcher: Watcher, ports: DemoPorts) -> None:
        if not 6.0 <= watcher.t_s <= 20.0 or watcher.t_s < self.next_t:
            return
        self.next_t = watcher.t_s + 0.25
        if self.bus is None:
            from companion.config import ZenohConfig  # noqa: PLC0415
            from companion.io.zenoh_bus import ZenohBus  # noqa: PLC0415

            self.bus = ZenohBus(ZenohConfig(connect=[f"tcp/127.0.0.1:{ports.sim_zenoh_tcp}"]),
                                subscribe_bearings=False)
        junk = [b"not json", b'{"stamp": 1, "frame": "ned"}', os.urandom(64),
                b'{"stamp": 1e9, "frame": "ned", "detections": [{"id": "A", "bearing": [9, 9, 9]}]}']
        self.bus.put(self.key, junk[self.sent % len(junk)])
        self.sock.sendto(self.rng.bytes(int(self.rng.integers(1, 300))),
                         ("127.0.0.1", ports.mavlink_udp))
        self.sent += 1

    def close(self) -> None:
        if self.bus is not None:
            self.bus.close()
        self.sock.close()


def test_demo_camera_outage_occlusion_and_garbage(fault_flights: dict[str, Any]) -> None:
    m, ticks, events = flight(fault_flights, "camera")
    assert fault_flights["garbage_sent"] >= 20
    assert m["arrived"] and m["companion_exit"] == 0
    trans = transitions(events)
    # The camera stops at t = 9 s and resumes at 11 s. The tracker drops landmarks after
    # tracker.hold_s (0.3 s), before timeouts.bearings_s (0.5 s): whichever comes first stops
    # the vehicle. How soon after 9 s a loaded machine's companion notices is its speed; what
    # holds on any machine: it holds before the camera is back, and on its own clock it never
    # commands an acceleration on bearings older than the timeout.
    holds = [e for e in events if e["event"] == "state" and e["to"] == "HOLD"
             and 9.0 < sim_t(m, e["t"]) < 11.0]
    assert holds and holds[0]["reason"] in ("under 2 landmarks", "bearings lost")
    t_hold = sim_t(m, holds[0]["t"])
    last_frame = max(t["t"] for t in ticks if t["frame"] and t["t"] <= holds[0]["t"])
    accel_after = [t for t in ticks if last_frame < t["t"] <= holds[0]["t"] and t["action"] == "accel"]
    assert all(t["t"] - last_frame <= 0.5 + 0.1 for t in accel_after)  # a tick and the log's stamp
    held = [t for t in ticks if t_hold + 0.1 <= sim_t(m, t["t"]) <= 10.9]
    assert all(t["state"] == "HOLD" and t["action"] == "stop" for t in held)
    resumed = [e for e in events if e["event"] == "state" and e["from"] == "HOLD"
               and e["to"] == "HOMING" and sim_t(m, e["t"]) > t_hold]
    assert resumed and 11.0 <= sim_t(m, resumed[0]["t"]) < 14.6  # back before the occlusion
    # Holding brakes the vehicle: the truth speed falls under the zero-velocity setpoints
    # (checked where the hold lasted a second before the camera came back).
    speed = {round(row[0], 1): row[3] for row in m["watcher"].truth_log}
    if t_hold + 1.0 <= 10.9:
        assert speed[10.9] < 0.5 * max(speed[round(t_hold, 1)], 0.2)
    # Occlusion: the field flies on B and C alone while A is hidden (never a hold for want of
    # landmarks: two are enough), and A comes back.
    # A leaves the track tracker.hold_s (0.3 s) after its last frame, and the frames reach the
    # companion a machine's latency after their capture: measured from the first tick without
    # A (which must come while A is still hidden), A never flickers back until 18.8 s.
    gone = [t for t in ticks if 14.0 <= sim_t(m, t["t"]) <= 18.8 and "A" not in t["visible"]]
    assert gone and sim_t(m, gone[0]["t"]) < 16.0
    hidden = [t for t in ticks if gone[0]["t"] <= t["t"] and sim_t(m, t["t"]) <= 18.8]
    assert hidden and all("A" not in t["visible"] for t in hidden)
    assert any(t["state"] == "HOMING" and t["action"] == "accel" for t in hidden)
    assert not [e for e in events if e["event"] == "state" and e["to"] == "HOLD"
                and e["reason"] == "under 2 landmarks" and 14.6 <= sim_t(m, e["t"]) <= 18.8]
    back = [t for t in ticks if sim_t(m, t["t"]) >= 19.5]
    assert back and "A" in back[-1]["visible"]
    assert ("HOMING", "ARRIVED", "arrived") in trans
    # Garbage changed nothing but the rejected counters.
    assert m["bearing_msgs_rejected"] >= 10
    # Each random datagram is its own frame boundary, so each is rejected at least once.
    assert m["mavlink_rejected"] >= fault_flights["garbage_sent"]
    assert m["mavlink_rejected"] + m["mavlink_bytes_discarded"] >= 1000
    assert m["fov_violations"] == 0


def test_demo_link_cut_and_pilot_takes_over_in_loiter(fault_flights: dict[str, Any]) -> None:
    m, ticks, events = flight(fault_flights, "link")
    assert m["arrived"] and m["companion_exit"] == 0
    waits = [e for e in events if e["event"] == "state" and e["to"] == "WAIT_MODE"
             and e["reason"] == "pilot left the mode"]
    assert len(waits) == 1
    t_left = sim_t(m, waits[0]["t"])
    # The pilot selects LOITER at 14 s; the next 1 Hz heartbeat shows it (by 15 s on an idle
    # machine), and on any machine before the pilot hands back at 17 s.
    assert 14.0 <= t_left < 17.0
    # From the tick that saw LOITER until the pilot's GUIDED, nothing is commanded.
    back = [e for e in events if e["event"] == "state" and e["from"] == "WAIT_MODE"
            and sim_t(m, e["t"]) > t_left]
    assert back and 17.0 <= sim_t(m, back[0]["t"]) < 20.0
    silent = [t for t in ticks if waits[0]["t"] <= t["t"] < back[0]["t"]]
    assert silent and all(t["action"] == "silent" for t in silent)
    assert not [e for e in events if e["event"] == "mode_request" and e["mode"] == "GUIDED"]
    # The 1.5 s cut (one heartbeat lost) is shorter than timeouts.autopilot_s: no WAIT_LINK.
    # The cut was real and seen: with no velocity report the companion held during it.
    cut_holds = [e for e in events if e["event"] == "state" and e["to"] == "HOLD"
                 and e["reason"] == "no velocity" and 9.3 <= sim_t(m, e["t"]) < 12.0]
    assert cut_holds
    assert not [e for e in events if e["event"] == "state" and e["to"] == "WAIT_LINK"]
