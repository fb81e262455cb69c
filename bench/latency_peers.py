"""The two peers bench/latency.py plays against a real ``homing fly``: the autopilot (plain UDP,
pymavlink's dialect object, every setpoint timed on arrival) and the camera (a Zenoh peer
publishing stamped frames), plus the mission they share, a status watcher and the helpers that
time and match frames to setpoints. See bench/latency.py for the method; everything on 127.0.0.1.
"""

from __future__ import annotations

import bisect
import contextlib
import math
import os
import select
import socket
import struct
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.core.measurement import bearings_from
from companion.core.types import BearingFrame, Detection
from companion.io.zenoh_bus import ZenohBus
from companion.protocol.bearing_codec import StatusMessage, decode_status, encode_bearings
from sim.lockstep.scenarios import random_world_raw

OFFSET_FROM_HOME_M = np.array([1.5, 0.0, -1.0])
NOISE_DEG = 0.2
HEARTBEAT_PERIOD_S = 1.0
POSITION_PERIOD_S = 0.04
GUIDED = 4
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
ABORT = threading.Event()
"""Set by SIGINT / SIGTERM: the running case ends, its processes are stopped, nothing is saved."""


def free_port(kind: int) -> int:
    """A port on 127.0.0.1 that is free right now."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def geometry(k: int) -> tuple[list[str], np.ndarray, np.ndarray, float]:
    """Landmark ids, their positions (NED m), home (NED m) and the mission's fov_deg."""
    world_fov, mission_fov = (100.0, 120.0) if k > 16 else (90.0, 90.0)
    for seed in range(100):
        try:
            raw = random_world_raw(seed, k_range=(k, k), fov_deg=world_fov, margin_deg=10.0)
        except RuntimeError:
            continue
        ids = list(raw["landmarks"])
        return ids, np.array(list(raw["landmarks"].values())), np.array(raw["home"]), mission_fov
    raise RuntimeError(f"no random world with {k} landmarks")


def write_mission(path: Path, k: int, control_hz: float, udp_port: int, tcp_port: int,
                  engine: str = "stacked") -> dict[str, Any]:
    """Write a mission for k landmarks (tracker ``engine``); returns what the camera needs."""
    ids, landmarks, home, fov = geometry(k)
    home_b = bearings_from(home, landmarks)
    view_b = bearings_from(home + OFFSET_FROM_HOME_M, landmarks)
    mission = {
        "landmarks": ids,
        "home": {"bearings": {i: [round(float(c), 6) for c in b] for i, b in zip(ids, home_b, strict=True)}},
        "fov_deg": fov,
        "control": {"rate_hz": control_hz},
        "mavlink": {"url": f"udpin:127.0.0.1:{udp_port}", "autopilot": "ardupilot"},
        "zenoh": {"mode": "peer", "connect": [], "listen": [f"tcp/127.0.0.1:{tcp_port}"]},
        "gimbal": {"enabled": False},
        "tracker": {"engine": engine},
    }
    path.write_text(yaml.safe_dump(mission, sort_keys=False))
    cos = np.clip(view_b @ view_b.T, -1.0, 1.0)
    return {"ids": ids, "bearings": view_b, "fov_deg": fov,
            "widest_pair_deg": math.degrees(float(np.arccos(cos.min())))}


class Autopilot:
    """ArduPilot-like MAVLink peer on a loopback UDP socket; times every setpoint."""

    def __init__(self, companion_port: int) -> None:
        self.addr = ("127.0.0.1", companion_port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))  # loopback before the first send (docs/interfaces.md, network rule)
        self.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        self.tx = mav.MAVLink(None, 1, 1)
        self.rx = mav.MAVLink(None, 1, 1)
        self.rx.robust_parsing = True
        self.tx_lock = threading.Lock()
        self.stop = threading.Event()
        self.setpoints: list[tuple[float, float, int]] = []  # perf_counter, kernel wall s, mask
        self.acks = 0
        self.statustexts: list[tuple[float, str]] = []  # perf_counter, text (state changes)
        self.boot = time.monotonic()
        self.rng = np.random.default_rng(7)
        self.threads = [threading.Thread(target=self._recv_loop, daemon=True),
                        threading.Thread(target=self._telemetry_loop, daemon=True)]
        for t in self.threads:
            t.start()

    def _send(self, msg: Any) -> None:
        with self.tx_lock:
            data = msg.pack(self.tx)
        with contextlib.suppress(OSError):  # companion not bound yet / gone
            self.sock.sendto(data, self.addr)

    def _telemetry_loop(self) -> None:
        next_hb = next_pos = time.monotonic()
        while not self.stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                next_hb += HEARTBEAT_PERIOD_S
                self._send(self.tx.heartbeat_encode(
                    mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
                    mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_SAFETY_ARMED,
                    GUIDED, mav.MAV_STATE_ACTIVE))
            if now >= next_pos:
                next_pos += POSITION_PERIOD_S
                v = 0.02 + 0.01 * self.rng.standard_normal(3)
                self._send(self.tx.local_position_ned_encode(
                    int((now - self.boot) * 1000) & 0xFFFFFFFF, 0.0, 0.0, -10.0,
                    float(v[0]), float(v[1]), float(v[2])))
            self.stop.wait(max(0.0, min(next_hb, next_pos) - time.monotonic()))

    def _recv_loop(self) -> None:
        ancbuf = socket.CMSG_SPACE(16)
        while not self.stop.is_set():
            ready, _, _ = select.select([self.sock], [], [], 0.1)
            if not ready:
                continue
            try:
                data, anc, _, _ = self.sock.recvmsg(65535, ancbuf)
            except OSError:
                continue
            t_rx = time.perf_counter()
            kernel_s = math.nan
            for level, kind, cdata in anc:
                if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(cdata) >= 16:
                    sec, nsec = struct.unpack("qq", cdata[:16])
                    kernel_s = sec + nsec * 1e-9
            try:
                msgs = self.rx.parse_buffer(data) or []
            except mav.MAVError:
                continue
            for m in msgs:
                mid = m.get_msgId()
                if mid == mav.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED:
                    self.setpoints.append((t_rx, kernel_s, int(m.type_mask)))
                elif mid == mav.MAVLINK_MSG_ID_STATUSTEXT:
                    self.statustexts.append((t_rx, str(m.text).rstrip("\x00")))
                elif mid == mav.MAVLINK_MSG_ID_COMMAND_LONG:
                    self.acks += 1
                    self._send(self.tx.command_ack_encode(m.command, mav.MAV_RESULT_ACCEPTED))

    def close(self) -> None:
        self.stop.set()
        for t in self.threads:
            t.join(2.0)
        self.sock.close()


@dataclass
class Camera:
    """Publishes perturbed bearing frames; keeps (perf_counter, wall) publish times."""

    bus: ZenohBus
    ids: list[str]
    bearings: np.ndarray
    rate_hz: float
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(11))
    published: list[tuple[float, float]] = field(default_factory=list)

    def frame(self) -> bytes:
        noise = np.radians(NOISE_DEG) * self.rng.standard_normal(self.bearings.shape)
        b = self.bearings + noise
        b /= np.linalg.norm(b, axis=1, keepdims=True)
        stamp = time.time()
        dets = tuple(Detection(landmark_id=i, bearing_ned=row) for i, row in zip(self.ids, b, strict=True))
        return encode_bearings(BearingFrame(stamp_s=stamp, detections=dets))

    def run_until(self, deadline: float, keep: bool, until: threading.Event | None = None) -> None:
        period = 1.0 / self.rate_hz
        nxt = time.perf_counter()
        while nxt < deadline and not ABORT.is_set() and not (until is not None and until.is_set()):
            delay = nxt - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            payload = self.frame()
            t_wall, t_pub = time.time(), time.perf_counter()
            self.bus.put("homing/bearings", payload)
            if keep:
                self.published.append((t_pub, t_wall))
            nxt += period
            if nxt < time.perf_counter() - period:
                nxt = time.perf_counter()  # fell behind (loaded machine): do not burst


class StatusWatch:
    """Newest companion status; counts the statuses seen per state since :meth:`count_from_now`."""

    def __init__(self, bus: ZenohBus) -> None:
        self.sub = bus.subscribe("homing/status", decode_status)
        self.homing = threading.Event()
        self.states: dict[str, int] = {}
        self._counting = False
        self._seq = 0

    def latest(self) -> StatusMessage | None:
        got = self.sub.latest()
        if got is None:
            return None
        if got.value.state == "HOMING":
            self.homing.set()
        if self._counting and got.seq != self._seq:
            self.states[got.value.state] = self.states.get(got.value.state, 0) + 1
        self._seq = got.seq
        return got.value

    def count_from_now(self) -> None:
        self.states = {}
        self._counting = True


def proc_cpu_s(pid: int) -> float:
    """utime + stime of a process (all its threads), seconds."""
    return proc_cpu_s_path(Path(f"/proc/{pid}/stat"))


def thread_cpu_s(pid: int) -> dict[str, float]:
    """utime + stime per thread name (``/proc/PID/task/*/comm``, equal names summed), seconds."""
    out: dict[str, float] = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        with contextlib.suppress(OSError, ValueError):
            name = (task / "comm").read_text().strip()
            out[name] = out.get(name, 0.0) + proc_cpu_s_path(task / "stat")
    return out


def context_switches(pid: int) -> tuple[int, int]:
    """(voluntary, involuntary) context switches summed over a process's threads
    (``/proc/PID/task/*/status``): a thread that blocks and is woken counts one voluntary."""
    vol = invol = 0
    for task in Path(f"/proc/{pid}/task").iterdir():
        with contextlib.suppress(OSError, ValueError):
            for line in (task / "status").read_text().splitlines():
                if line.startswith("voluntary_ctxt_switches:"):
                    vol += int(line.split()[1])
                elif line.startswith("nonvoluntary_ctxt_switches:"):
                    invol += int(line.split()[1])
    return vol, invol


def thread_switches(pid: int) -> dict[str, int]:
    """Voluntary context switches per thread name (``/proc/PID/task/*``, equal names summed):
    how often each thread blocked and was woken."""
    out: dict[str, int] = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        with contextlib.suppress(OSError, ValueError):
            name = (task / "comm").read_text().strip()
            for line in (task / "status").read_text().splitlines():
                if line.startswith("voluntary_ctxt_switches:"):
                    out[name] = out.get(name, 0) + int(line.split()[1])
    return out


def proc_cpu_s_path(stat: Path) -> float:
    raw = stat.read_text()
    fields = raw[raw.rindex(")") + 2:].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def pct(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else math.nan


def match(pub: list[float], rx: list[float]) -> tuple[dict[int, float], int, int]:
    """Setpoints to frames (see module docstring): {frame: rx time}, extras, ambiguous groups."""
    out: dict[int, float] = {}
    extra = ambiguous = 0
    next_free = j = 0
    while j < len(rx):
        newest = bisect.bisect_left(pub, rx[j]) - 1
        if newest < next_free:
            extra += 1
            j += 1
            continue
        bound = pub[newest + 1] if newest + 1 < len(pub) else math.inf
        j2 = bisect.bisect_left(rx, bound, lo=j)
        candidates = newest - next_free + 1
        take = min(j2 - j, candidates)
        if candidates > 1:
            ambiguous += 1
        for n in range(take):
            out[newest - take + 1 + n] = rx[j + n]
        extra += (j2 - j) - take
        next_free = newest + 1
        j = j2
    return out, extra, ambiguous
