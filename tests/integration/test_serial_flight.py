"""A flight over the serial transport: ``homing fly`` and ``homing sim`` on a pseudo-terminal link.

On a drone the companion computer reaches the flight controller over a UART
(``mavlink.url: /dev/ttyAMA0,921600``: companion.io.mavlink_transport.SerialTransport, through
pymavlink's ``mavserial`` and pyserial). Here two pseudo-terminal pairs stand for the cable:
the mock autopilot opens one slave (``/dev/pts/A,921600`` as its world's ``mavlink.url``), the
companion the other (``/dev/pts/B,921600`` in its mission), and a relay thread in the test
copies bytes between the two masters both ways, as a null-modem cable would, cutting each
write in two so that frames straddle reads as they do on a UART. Bearings come
over loopback Zenoh from the sim's camera node and the truth over a loopback UDP stream, as in
``homing demo`` (sim/demo.py); the flight (ArduPilot flavour, the shipped default world, a start
5-6 m from home) must arrive, be declared, hand over to LOITER, and the companion must exit 0
with no traceback.

A pty has no baud rate: the 921600 in the URLs is set on the terminal (termios accepts it) but
nothing paces the bytes, so this checks the byte stream (framing across reads, both
directions, opening and closing the device), not the timing or the bandwidth of a real UART
(about 92 kB/s at 921600 8N1, against a few kB/s that a flight uses).
"""

from __future__ import annotations

import contextlib
import json
import os
import random
import re
import select
import signal
import socket
import subprocess
import sys
import threading
import time
import tty
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

from companion.config import ZenohConfig
from companion.protocol.bearing_codec import decode_status
from sim.demo import DemoFiles, Watcher, companion_failure, write_inputs
from sim.lockstep.world import load_world
from tests.conftest import REPO, free_port
from tests.integration.test_demo_e2e import WORLDS, close_start, read_log, transitions

pytestmark = pytest.mark.timeout(180)

BAUD = 921600
MAX_TIME_S = 90.0
MAX_FRAME_BYTES = 280  # MAVLink 2: 10 header + 255 payload + 2 CRC + 13 signature


class PtyCable:
    """Two pseudo-terminal pairs joined master to master by two relay threads, one per way.

    Whatever a process writes to ``device_a`` another reads from ``device_b``, and back. A
    UART delivers bytes one by one, so a reader's ``read`` ends anywhere in a frame; a pty
    would hand over each write whole. The relay therefore splits every chunk it forwards at
    a random byte and sends the rest ``SPLIT_GAP_S`` later, so that frames straddle reads as
    on a real port. The test keeps both slaves open (raw mode), so that a master never reads
    EIO while no process has its slave open; bytes that find the far side full are dropped
    and counted, as a UART without flow control would lose them.
    """

    SPLIT_GAP_S = 0.004

    def __init__(self, seed: int = 0) -> None:
        self.master_a, self.slave_a = os.openpty()
        self.master_b, self.slave_b = os.openpty()
        for fd in (self.slave_a, self.slave_b):
            tty.setraw(fd)
        for fd in (self.master_a, self.master_b):
            os.set_blocking(fd, False)
        self.device_a, self.device_b = os.ttyname(self.slave_a), os.ttyname(self.slave_b)
        self.forwarded = {"a_to_b": 0, "b_to_a": 0}
        self.splits = 0
        self.dropped = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(target=self._relay, args=(self.master_a, self.master_b, "a_to_b",
                                                       random.Random(seed)), daemon=True),
            threading.Thread(target=self._relay, args=(self.master_b, self.master_a, "b_to_a",
                                                       random.Random(seed + 1)), daemon=True)]
        for thread in self._threads:
            thread.start()

    def _relay(self, src: int, dst: int, way: str, rng: random.Random) -> None:
        while not self._stop.is_set():
            readable, _, _ = select.select([src], [], [], 0.05)
            if not readable:
                continue
            try:
                data = os.read(src, 65536)
            except (BlockingIOError, InterruptedError):
                continue
            cut = rng.randint(1, len(data) - 1) if len(data) > 1 else len(data)
            written = self._write(dst, data[:cut])
            if cut < len(data):
                time.sleep(self.SPLIT_GAP_S)
                written += self._write(dst, data[cut:])
            with self._lock:
                self.forwarded[way] += len(data)
                self.splits += cut < len(data)
                self.dropped += len(data) - written

    @staticmethod
    def _write(fd: int, data: bytes) -> int:
        try:
            return os.write(fd, data)
        except BlockingIOError:
            return 0

    def close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=2.0)
        for fd in (self.master_a, self.slave_a, self.master_b, self.slave_b):
            with contextlib.suppress(OSError):
                os.close(fd)


@contextlib.contextmanager
def homing(args: list[str], stderr: Path, stop_signal: int) -> Iterator[subprocess.Popen[bytes]]:
    """``homing ARGS`` as a process; always ended (``stop_signal``, then kill) on exit."""
    with stderr.open("w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "companion.cli", *args], cwd=REPO,
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err)
        try:
            yield proc
        finally:
            if proc.poll() is None:
                proc.send_signal(stop_signal)
                try:
                    proc.wait(timeout=8)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(timeout=5)


def _serial_inputs(tmp: Path, cable: PtyCable) -> tuple[DemoFiles, int, int]:
    """World and mission as ``homing demo`` writes them, with the MAVLink endpoints moved to
    the two ends of the cable. Returns the files, the companion's Zenoh port (its status) and
    the truth port."""
    files = DemoFiles(tmp, tmp / "world.yaml", tmp / "mission.yaml", tmp / "flight.jsonl",
                      None, None)
    zenoh_sim, zenoh_fly = free_port(socket.SOCK_STREAM), free_port(socket.SOCK_STREAM)
    world_file = WORLDS / "default.yaml"
    write_inputs(load_world(world_file), files, free_port(), zenoh_sim, zenoh_fly,
                 {"start": close_start(world_file, 3), "max_time_s": MAX_TIME_S})
    for path, url in ((files.world, f"{cable.device_a},{BAUD}"),
                      (files.mission, f"{cable.device_b},{BAUD}")):
        raw = yaml.safe_load(path.read_text())
        raw["mavlink"]["url"] = url
        path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return files, zenoh_fly, free_port()


@pytest.fixture(scope="module")
def serial_flight(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    from companion.io.zenoh_bus import ZenohBus  # noqa: PLC0415 (zenoh)

    tmp = tmp_path_factory.mktemp("serial")
    cable = PtyCable()
    try:
        files, zenoh_fly, truth_port = _serial_inputs(tmp, cable)
        world = load_world(files.world)
        watcher = Watcher(world)
        truth = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        truth.bind(("127.0.0.1", truth_port))
        truth.setblocking(False)
        bus = None
        try:
            with homing(["sim", str(files.world), "--truth-out", f"udp:127.0.0.1:{truth_port}"],
                        files.sim_log, signal.SIGTERM) as sim, \
                    homing(["fly", str(files.mission), "--log", str(files.log)], files.fly_log,
                           signal.SIGINT) as fly:
                bus = ZenohBus(ZenohConfig(mode="peer", connect=[f"tcp/127.0.0.1:{zenoh_fly}"],
                                           listen=[], status_key=world.mission.zenoh.status_key),
                               subscribe_bearings=False)
                status = bus.subscribe(world.mission.zenoh.status_key, decode_status)
                seq, exited_at = 0, None
                deadline = time.monotonic() + MAX_TIME_S + 30.0
                while time.monotonic() < deadline and sim.poll() is None:
                    select.select([truth], [], [], 0.02)
                    with contextlib.suppress(BlockingIOError):
                        while True:
                            watcher.on_truth(json.loads(truth.recv(65536)))
                    got = status.latest()
                    if got is not None and got.seq != seq:
                        seq = got.seq
                        watcher.on_status(got.value)
                    if watcher.t_s > MAX_TIME_S:
                        break
                    if fly.poll() is not None:
                        # The companion is done: watch the hand-over for 3 s of sim time.
                        exited_at = exited_at if exited_at is not None else watcher.t_s
                        if watcher.t_s - exited_at > 3.0:
                            break
                fly_running_at_end = fly.poll() is None
            fly_exit = fly.returncode
        finally:
            truth.close()
            if bus is not None:
                bus.close()
    finally:
        cable.close()
    ticks, events = read_log(files.log)
    extra = watcher.status.extra if watcher.status is not None else {}
    return {"metrics": watcher.rec.finish(), "modes": watcher.modes, "fly_exit": fly_exit,
            "fly_link": extra,
            "fly_running_at_end": fly_running_at_end,
            "failure": companion_failure(fly_exit, files.fly_log), "ticks": ticks,
            "events": events, "cable": cable, "devices": (cable.device_a, cable.device_b),
            "sim_stderr": files.sim_log.read_text(), "fly_stderr": files.fly_log.read_text()}


def test_serial_flight_arrives_and_hands_over_to_loiter(serial_flight: dict[str, Any]) -> None:
    m = serial_flight["metrics"]

    assert m["arrived"], m
    assert m["declared_arrived"] and m["error_at_declaration_m"] <= 0.3, m
    trans = transitions(serial_flight["events"])
    assert ("HOMING", "ARRIVED", "arrived") in trans and trans[-1][1] == "DONE"
    requests = [(e["intent"], e["mode"]) for e in serial_flight["events"]
                if e["event"] == "mode_request"]
    assert requests == [("hold", "LOITER")]
    assert serial_flight["modes"][0][1] == "GUIDED" and serial_flight["modes"][-1][1] == "LOITER"


def test_serial_flight_companion_exits_cleanly(serial_flight: dict[str, Any]) -> None:
    assert not serial_flight["fly_running_at_end"], "the companion did not finish by itself"
    assert serial_flight["fly_exit"] == 0 and serial_flight["failure"] is None, \
        serial_flight["fly_stderr"][-2000:]


def test_serial_flight_went_over_the_pty_both_ways_intact(serial_flight: dict[str, Any]) -> None:
    cable = serial_flight["cable"]
    sim_device, fly_device = serial_flight["devices"]
    sent = serial_flight["metrics"]["setpoints_sent"]  # the companion's count (Zenoh status)
    summary = re.search(r"setpoints taken (\d+), dropped frames (\d+)", serial_flight["sim_stderr"])

    assert f"on {sim_device},{BAUD}" in serial_flight["sim_stderr"] and fly_device != sim_device
    assert cable.forwarded["a_to_b"] > 0 and cable.forwarded["b_to_a"] > 0
    assert cable.dropped == 0 and cable.splits > sent  # most frames were cut in two
    assert summary is not None, serial_flight["sim_stderr"]
    taken, dropped = int(summary[1]), int(summary[2])
    # Every setpoint the companion sent reached the mock whole (the last status can lag a
    # few), and no frame was garbled either way: framing across serial reads holds. A
    # receiver that opens its end mid-stream may lose the one frame in flight, no more.
    assert sent > 100 and sent - 5 <= taken <= sent + 30, (sent, taken)
    assert dropped <= 1
    link = serial_flight["fly_link"]
    assert link.get("mavlink_rejected", -1) <= 1 and 0 <= link.get("mavlink_bytes_discarded", -1) \
        <= MAX_FRAME_BYTES, link
    actions = [t["action"] for t in serial_flight["ticks"] if t["action"] != "silent"]
    assert actions and actions[-1] == "stop"
