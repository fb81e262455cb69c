"""What ``homing sim`` records beside the flight: the truth served live (``--foxglove``) and
the counts of the companion endpoint's tlog (``--tlog``)."""

from __future__ import annotations

import sys
from pathlib import Path

from companion.io.mavlink_transport import Transport
from companion.logs import truth as truth_log
from companion.logs.live import serve
from companion.logs.tlog import TlogTransport
from sim.lockstep.truth import SimTruth
from sim.lockstep.world import World


class LiveTruth:
    """Plugin: the truth (:mod:`companion.logs.truth`'s channels) on a Foxglove WebSocket
    server, sampled every physics step at the channels' rates (10 Hz pose and margin)."""

    def __init__(self, log: truth_log.TruthLog, url: str) -> None:
        self.log = log
        self.url = url

    @classmethod
    def serve(cls, world: World, endpoint: str) -> LiveTruth:
        """Start the server on ``endpoint`` (``[HOST:]PORT``); ConfigError if it cannot."""
        sink = serve(endpoint, "homing sim (truth)", truth_log.TOPICS, truth_log.PERIODS_S)
        log = truth_log.TruthLog(sink, list(world.landmark_ids), world.landmarks_m,
                                 world.home_m, world.camera.fov_deg)
        return cls(log, sink.server.url)

    def __call__(self, truth: SimTruth) -> None:
        self.log.sample(truth.stamp_s, truth.position_m, truth.velocity_m_s,
                        truth.camera_axis_ned)

    def close(self) -> None:
        self.log.close()


def report_tlog(path: Path, transport: Transport) -> None:
    """One line on stderr: how many frames the tlog holds each way."""
    if isinstance(transport, TlogTransport):
        print(f"homing sim: tlog {path}: {transport.frames_sent} frames sent, "
              f"{transport.frames_received} received", file=sys.stderr)
