"""In-process per-call timings for bench/latency.py (issue 22's budget): ``navigation_field``,
the safety filter's step and the whole ``Companion.step``, on the mission and geometry the
process benchmark flies (bench/latency_peers.py: k landmarks, the vehicle 1.5 m beside and 1 m
above home, 0.2 deg of bearing noise, the safety filter on, the gimbal off).

Method (the machine may be shared): each figure is timed in R blocks of n calls with
``time.thread_time`` (this thread's CPU time: a block that another process preempts is not
charged the other process's time, as wall time would charge it on a loaded machine) around
each block; the figure is the **minimum over the blocks of the block's mean CPU time per
call** (the cost with the least interference: cache and frequency effects remain), and the
median block is reported beside it. ``Companion.step`` runs with fake I/O (a link that reports an armed
GUIDED autopilot and a small velocity, a bus that drops the status) on a fake clock: 50 Hz
control ticks, a camera frame folded in before 3 ticks of 5 (30 Hz); the CPU time in
``Companion.step`` per tick and in ``Companion.ingest`` (the tracker's update) per frame are
accumulated separately over each block of 100 ticks.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from latency_peers import NOISE_DEG, write_mission

from companion.app import Companion
from companion.config import Mission, homing_params, load_mission
from companion.core.field import navigation_field
from companion.core.types import BearingFrame, Detection, FloatArray, VelocityReport
from companion.protocol.bearing_codec import StatusMessage
from companion.protocol.mavlink_events import Intent

VELOCITY_M_S = (0.02, 0.01, -0.01)


@dataclass
class Timing:
    """Per-call CPU microseconds: the minimum and the median over the blocks of the block mean."""

    min_us: float
    median_us: float


def time_calls(call: Callable[[], object], n: int = 100, blocks: int = 30) -> Timing:
    """``call`` in ``blocks`` blocks of ``n`` calls (module docstring)."""
    means = []
    for _ in range(blocks):
        t0 = time.thread_time()
        for _ in range(n):
            call()
        means.append((time.thread_time() - t0) / n * 1e6)
    return Timing(min(means), statistics.median(means))


@dataclass
class _Status:
    mode: str = "GUIDED"
    armed: bool = True


class _Link:
    """An alive, armed autopilot in GUIDED reporting a small velocity; sends go nowhere."""

    setpoints_sent = 0
    frames_rejected = 0
    bytes_discarded = 0
    stale_bytes = 0

    def __init__(self) -> None:
        self.status = _Status()
        self.now_s = 0.0
        self.velocity_ned = np.array(VELOCITY_M_S)

    def poll(self, now_s: float) -> object:
        self.now_s = now_s
        return ()

    def autopilot_alive(self, now_s: float, timeout_s: float = 3.0) -> bool:
        return True

    def velocity(self) -> VelocityReport | None:
        return VelocityReport(self.now_s, self.velocity_ned)

    def velocity_age_s(self, now_s: float) -> float:
        return 0.0

    def send_accel(self, accel_ned_m_s2: FloatArray) -> None:
        self.setpoints_sent += 1

    def send_velocity(self, velocity_ned_m_s: FloatArray, accel_ned_m_s2: FloatArray) -> None:
        self.setpoints_sent += 1

    def send_stop(self) -> None:
        self.setpoints_sent += 1

    def heading_rad(self, now_s: float) -> float | None:
        return None  # no ATTITUDE: the gimbal aims at the axis (its yaw held at the nadir)

    def send_gimbal(self, pitch_rad: float, yaw_rad: float) -> None:
        pass

    def send_statustext(self, text: str) -> None:
        pass

    def request(self, intent: Intent) -> None:
        pass


class _Bus:
    bearings_rejected = 0
    bearings_oversized = 0
    zenoh_refused = 0

    def wait_bearings(self, after_seq: int, timeout_s: float) -> None:
        return None

    def publish_status(self, status: StatusMessage) -> None:
        pass


class _Clock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def _mission(k: int, workdir: Path, engine: str) -> tuple[Mission, list[str], np.ndarray]:
    path = workdir / f"micro_k{k}.yaml"
    scene = write_mission(path, k, 50.0, 14550, 7447, engine)
    return load_mission(path), scene["ids"], scene["bearings"]


def micro(k: int, engine: str = "stacked", blocks: int = 30) -> dict[str, Timing]:
    """The per-call figures at k landmarks (keys ``field``, ``safety``, ``step``, ``ingest``)."""
    with tempfile.TemporaryDirectory(prefix="homing-micro-") as tmp:
        mission, ids, bearings = _mission(k, Path(tmp), engine)
    clock = _Clock()
    app = Companion(mission, _Link(), _Bus(), mono=clock, wall=clock)
    rng = np.random.default_rng(3)

    def frame(stamp_s: float) -> BearingFrame:
        b = bearings + math.radians(NOISE_DEG) * rng.standard_normal(bearings.shape)
        b /= np.linalg.norm(b, axis=1, keepdims=True)
        return BearingFrame(stamp_s, tuple(Detection(i, row) for i, row in zip(ids, b, strict=True)))

    def frames(n: int) -> list[BearingFrame | None]:
        """The next n ticks' frames (None on the ticks without one), made before the timing."""
        return [frame(clock.t + 0.02 * (m + 1)) if m % 5 in (0, 2, 3) else None
                for m in range(n)]

    def run(n: int) -> tuple[float, float]:
        """n ticks; (CPU s in Companion.step, CPU s in Companion.ingest)."""
        todo = frames(n)
        in_step = in_ingest = 0.0
        clock_cpu = time.thread_time
        for f in todo:
            clock.t += 0.02
            if f is not None:
                t0 = clock_cpu()
                app.ingest(f)
                in_ingest += clock_cpu() - t0
            t0 = clock_cpu()
            app.step(new_frame=f is not None)
            in_step += clock_cpu() - t0
        return in_step, in_ingest

    run(200)  # tracks confirmed, HOMING, the range estimates settled
    if app.supervisor.state.value != "HOMING":
        raise RuntimeError(f"the micro-benchmark companion is {app.supervisor.state.value}, "
                           "not HOMING")
    out = {}
    steps, ingests = [], []
    for _ in range(blocks):
        in_step, in_ingest = run(100)
        steps.append(in_step / 100 * 1e6)
        ingests.append(in_ingest / 60 * 1e6)  # 3 frames in 5 ticks
    out["step"] = Timing(min(steps), statistics.median(steps))
    out["ingest"] = Timing(min(ingests), statistics.median(ingests))
    tracked = app.tracker.estimate(clock.t)
    p = homing_params(mission)
    u = tracked.bearings_ned
    u_star = p.home_bearings
    out["field"] = time_calls(lambda: navigation_field(u, u_star, p.eps, p.terminal, p.range_proxy,
                                                       p.guard_margin,
                                                       tangential_gain=p.tangential_gain),
                              100, blocks)
    safety = app.safety
    if safety is None:
        raise RuntimeError("the micro-benchmark mission has the safety filter off")
    accel = np.array([0.3, -0.1, 0.05])
    velocity = np.array(VELOCITY_M_S)
    # The tracked bearings of one instant, stamped a tick apart (the range estimates advance).
    ticks = iter([dataclasses.replace(tracked, stamp_s=tracked.stamp_s + 0.02 * (n + 1))
                  for n in range(blocks * 100)])
    out["safety"] = time_calls(lambda: safety.step_tracked(next(ticks), velocity, accel), 100,
                               blocks)
    return out
