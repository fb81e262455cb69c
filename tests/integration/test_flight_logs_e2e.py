"""The flight logs of real processes: ``homing demo`` writes an MCAP flight log and the truth
that the ``mcap`` reader decodes channel by channel; a companion killed with SIGKILL mid-flight
leaves an MCAP file read up to its last complete chunk and a tlog pymavlink replays."""

from __future__ import annotations

import json
import os
import signal
import socket
import struct
import time
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from pymavlink import mavutil

from companion.cli import main
from companion.logs.mcap_sink import CHUNK_SPAN_S
from sim.demo import DemoFiles, run_demo, write_inputs
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS, free_port
from tests.integration.test_fly_signals import _end, _records, _spawn

pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]

START = [10.0, 6.0, -20.0]


def _decode_all(path: Path) -> dict[str, list[dict[str, Any]]]:
    """Every message of a finished MCAP file through the indexed reader, validated."""
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes
        validators = {ch.topic: jsonschema.Draft202012Validator(
            json.loads(summary.schemas[ch.schema_id].data)) for ch in summary.channels.values()}
        out: dict[str, list[dict[str, Any]]] = {t: [] for t in validators}
        for _s, ch, m in reader.iter_messages():
            data = json.loads(m.data)
            validators[ch.topic].validate(data)
            out[ch.topic].append(data)
    return out


def test_demo_writes_an_mcap_flight_log_and_the_truth(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    logs = [tmp_path / "flight.jsonl", tmp_path / "flight.mcap"]
    m = run_demo(CONFIGS / "worlds" / "default.yaml", tmp_path, plot=None, log=logs,
                 json_out=None, world_overrides={"start": [2.0, 1.5, -20.0]}, quiet=True)
    assert m["arrived"], (tmp_path / "fly.stderr.txt").read_text()
    flight = _decode_all(tmp_path / "flight.mcap")
    truth = _decode_all(tmp_path / "truth.mcap")
    assert all(flight[t] for t in ("/homing/state", "/homing/field", "/homing/accel",
                                   "/homing/scene", "/homing/events", "/homing/bearings/tracked"))
    assert [x["to"] for x in flight["/homing/transitions"]][-2:] == ["ARRIVED", "DONE"]
    assert truth["/truth/pose"] and truth["/truth/margin"] and truth["/truth/scene"]
    out = tmp_path / "summary.json"
    assert main(["log", str(tmp_path / "flight.mcap"), str(tmp_path / "truth.mcap"),
                 "--json", str(out)]) == 0
    s = json.loads(out.read_text())
    assert s["arrived"]
    # The demo measures the error when its watcher sees the status say "declared"; the log
    # at the ARRIVED transition from 10 Hz truth: the vehicle is slow there (< 0.2 m/s).
    assert abs(s["declaration_error_m"] - m["error_at_declaration_m"]) < 0.05


def test_a_sigkilled_companion_leaves_readable_mcap_and_tlog(tmp_path: Path,
                                                             monkeypatch: pytest.MonkeyPatch) -> None:
    world = load_world(CONFIGS / "worlds" / "default.yaml", overrides={"start": START})
    files = DemoFiles(tmp_path, tmp_path / "world.yaml", tmp_path / "mission.yaml",
                      tmp_path / "flight.jsonl", None, None)
    mav, zen, zen_fly = free_port(), free_port(socket.SOCK_STREAM), free_port(socket.SOCK_STREAM)
    write_inputs(world, files, mav, zen, zen_fly)
    mcap_path, tlog = tmp_path / "flight.mcap", tmp_path / "flight.tlog"
    with (tmp_path / "sim.err").open("w") as sim_err, (tmp_path / "fly.err").open("w") as fly_err:
        sim = _spawn(["sim", str(files.world)], sim_err)
        fly = _spawn(["fly", str(files.mission), "--log", str(files.log), "--log", str(mcap_path),
                      "--tlog", str(tlog)], fly_err)
        try:
            homing_since = None
            deadline = time.monotonic() + 40.0
            while time.monotonic() < deadline and fly.poll() is None:
                time.sleep(0.1)
                ticks = [r for r in _records(files.log) if r["kind"] == "tick"]
                if homing_since is None and ticks and ticks[-1]["state"] == "HOMING":
                    homing_since = ticks[-1]["t"]
                if homing_since is not None and ticks[-1]["t"] - homing_since >= 2 * CHUNK_SPAN_S:
                    break
            assert homing_since is not None, (tmp_path / "fly.err").read_text()
            fly.send_signal(signal.SIGKILL)
            fly.wait(5)
        finally:
            _end(fly)
            _end(sim)
    ticks = [r for r in _records(files.log) if r["kind"] == "tick"]
    last_tick = ticks[-1]["t"]
    # MCAP: read in order up to the last complete chunk, at most a chunk span behind the JSONL.
    times = []
    with mcap_path.open("rb") as f:
        try:
            for _s, _ch, m in NonSeekingReader(f).iter_messages(log_time_order=False):
                json.loads(m.data)
                times.append(m.log_time / 1e9)
        except (McapError, struct.error):  # the end of what the kill left
            pass
    assert times and max(times) >= last_tick - CHUNK_SPAN_S - 0.2
    # tlog: pymavlink replays it; the companion's setpoints are those its ticks sent.
    saved = (mavutil.mavlink, mavutil.current_dialect)
    monkeypatch.setenv("MAVLINK20", "1")
    mavutil.set_dialect("ardupilotmega")
    try:
        conn = mavutil.mavlink_connection(str(tlog))
        msgs = []
        while (msg := conn.recv_msg()) is not None:
            msgs.append(msg)
        conn.close()
    finally:
        mavutil.mavlink, mavutil.current_dialect = saved
    bad = [x for x in msgs if x.get_type() == "BAD_DATA"]
    assert len(bad) <= 1  # at most the record the kill cut
    kinds = [(x.get_srcComponent(), x.get_type()) for x in msgs if x.get_type() != "BAD_DATA"]
    assert (191, "HEARTBEAT") in kinds and (1, "HEARTBEAT") in kinds
    setpoints = kinds.count((191, "SET_POSITION_TARGET_LOCAL_NED"))
    # One setpoint (acceleration or stop) per tick that acts; the tlog is flushed at each
    # poll, so the kill can cost the last tick's frames (and the JSONL line of the last tick).
    acting = sum(1 for r in ticks if r["action"] != "silent")
    assert acting - 2 <= setpoints <= acting + 1, (setpoints, acting)
    assert os.path.getsize(tlog) > 0
