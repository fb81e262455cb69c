"""``homing sim --tlog FILE``: every MAVLink frame the mock autopilot sends and receives on the
companion's endpoint, in the format of ``homing fly --tlog``, read back by pymavlink's own tlog
reader (``mavutil.mavlink_connection(FILE)``) with the counts a ground station on the other
end of the link saw, message type by message type."""

from __future__ import annotations

import re
from collections import Counter
from pathlib import Path

import pytest

from tests.conftest import free_port
from tests.integration.sim_process import GroundStation, mavutil, sim_process, write_world

pytestmark = [pytest.mark.slow, pytest.mark.timeout(60)]


def test_sim_tlog_replays_in_pymavlink_with_the_links_counts(tmp_path: Path) -> None:
    port = free_port()
    world = write_world(tmp_path, "w", mavlink={"url": f"udpout:127.0.0.1:{port}"})
    tlog = tmp_path / "sim.tlog"
    gcs = GroundStation(port)
    seen: Counter[str] = Counter()
    sent: Counter[str] = Counter()
    try:
        with sim_process(world, "--tlog", str(tlog), "--duration", "3") as proc:
            gcs.wait("HEARTBEAT", timeout_s=15.0)
            seen["HEARTBEAT"] += 1
            while proc.poll() is None:
                msg = gcs.conn.recv_match(blocking=True, timeout=0.05)
                if msg is not None and msg.get_type() != "BAD_DATA":
                    seen[msg.get_type()] += 1
                if sum(sent.values()) < 40:
                    gcs.conn.mav.heartbeat_send(6, 8, 0, 0, 0)
                    sent["HEARTBEAT"] += 1
                    gcs.conn.mav.command_long_send(1, 1, 512, 0, 33, 0, 0, 0, 0, 0, 0)
                    sent["COMMAND_LONG"] += 1
            err = proc.stderr.read().decode() if proc.stderr else ""
        while (msg := gcs.conn.recv_match(blocking=False)) is not None:
            if msg.get_type() != "BAD_DATA":
                seen[msg.get_type()] += 1
    finally:
        gcs.close()
    # The station's socket was bound before the sim started: it received every frame sent.
    replay = mavutil.mavlink_connection(str(tlog))
    from_sim: Counter[str] = Counter()
    to_sim: Counter[str] = Counter()
    while (msg := replay.recv_msg()) is not None:
        if msg.get_type() == "BAD_DATA":
            continue
        (from_sim if msg.get_srcSystem() == 1 else to_sim)[msg.get_type()] += 1
    replay.close()
    assert to_sim == sent and sum(sent.values()) == 40
    assert from_sim == seen and seen["HEARTBEAT"] >= 2 and seen["COMMAND_ACK"] >= 1
    m = re.search(r"tlog \S+: (\d+) frames sent, (\d+) received", err)
    assert m is not None, err
    assert (int(m[1]), int(m[2])) == (sum(from_sim.values()), sum(to_sim.values()))
