"""Benchmark aid: every output of ``Companion.step`` over a scripted run, to compare two trees.

Run: ``.venv/bin/python bench/step_outputs.py [--ticks 1500]`` (this tree: one SHA-256 digest
per case), or ``.venv/bin/python bench/step_outputs.py --compare BEFORE_TREE AFTER_TREE``
(each tree in a fresh process whose ``PYTHONPATH`` puts its ``companion`` first, as
bench/micro_ab.py runs them; prints whether every case's outputs are identical and, where
not, the first record that differs). A tree is a checkout (``git archive COMMIT | tar -x -C
DIR``).

The run: bench/latency_micro.py's mission and geometry (k landmarks, 0.2 deg of bearing
noise, the safety filter on) on a fake clock and fake I/O, 50 Hz ticks, a frame before 3
ticks of 5. The vehicle wanders about its start (1.5 m beside and 1 m above home) on a
scripted path, not the law's (up to about 1.5 m/s, so the range estimators learn from true
parallax), its frames the bearings from there; the reported velocity is the path's with
noise; landmarks dropped from frames at random, a landmark id the mission does not know, a
2 s camera outage (the bearings' timeout: HOLD and back) and a stretch of hovering.
Recorded, with every float's repr: the setpoints (acceleration, velocity and feed-forward,
stop), STATUSTEXTs, mode requests, gimbal commands, each status message, every flight-log
record (header, ticks, events) and the stderr lines (INFO and up). Cases: k = 4 and 16 on
the ArduPilot mission, k = 4 with a safety margin that makes the filter act, k = 4 and 16
with ``control.gain_schedule: range``, ``mavlink.autopilot: px4`` (PX4's defaults: acceleration
setpoints, the schedule and the inertial velocity) and PX4 with ``control.velocity_correction: bearings`` (the
schedules with ``schedule_range_m`` 40, beyond the landmarks' range, so the scale moves), and
PX4's defaults at k = 4 and 16 on a path near home (:data:`PATHS`) where the inertial velocity
filter runs (on the default path the ``px4_k4`` case's filter never starts).
Nothing is timed and nothing is asserted.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import logging
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from latency_micro import NOISE_DEG, _Clock  # bench/ on sys.path
from latency_peers import OFFSET_FROM_HOME_M, geometry, write_mission

from companion.app import Companion
from companion.config import load_mission
from companion.core.types import BearingFrame, Detection, VelocityReport
from companion.protocol.mavlink_events import intent_mode

BENCH = Path(__file__).resolve().parent
CLOSE = {"schedule_range_m": 40.0}  # the landmarks are about 17 m away: s below 1
CASES: dict[str, tuple[int, dict[str, Any]]] = {
    "ardupilot_k4": (4, {}),
    "ardupilot_k16": (16, {}),
    "narrow_margin_k4": (4, {"safety": {"enabled": True, "margin_deg": 17.0}}),
    "schedule_k4": (4, {"control": {"gain_schedule": "range", **CLOSE}}),
    "schedule_k16": (16, {"control": {"gain_schedule": "range", **CLOSE}}),
    "px4_k4": (4, {"mavlink": {"autopilot": "px4"}, "control": CLOSE}),
    "px4_correction_k4": (4, {"mavlink": {"autopilot": "px4"},
                              "control": {"velocity_correction": "bearings", **CLOSE}}),
    "px4_inertial_k4": (4, {"mavlink": {"autopilot": "px4"}, "control": CLOSE}),
    "px4_inertial_k16": (16, {"mavlink": {"autopilot": "px4"}, "control": CLOSE}),
}
PATHS: dict[str, tuple[tuple[float, float, float], float, float]] = {
    "px4_inertial_k4": ((0.4, 0.0, -0.3), 0.1, 4.0),
    "px4_inertial_k16": ((0.4, 0.0, -0.3), 0.1, 4.0),
}
"""Cases whose path is not the default: (its centre from home NED m, the amplitudes' and the
frequencies' factors). The ``px4_inertial`` cases wander 0.3-0.6 m about a point 0.5 m from
home at up to 0.6 m/s, inside the inertial velocity filter's 6 deg of home, so it starts,
measures and runs (PX4's defaults: ``control.velocity_source: bearings_inertial``); on the
default path it never starts (the bearings leave that zone)."""


def plain(x: Any) -> Any:
    """``x`` with arrays as lists and dataclasses as dicts (floats kept: repr is exact)."""
    if isinstance(x, np.ndarray):
        return plain(x.tolist())
    if isinstance(x, np.generic):
        return plain(x.item())
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: plain(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [plain(v) for v in x]
    return x


class Recorder:
    """The fake link, bus and flight log: each output appended as one line."""

    setpoints_sent = 0
    frames_rejected = 0
    bytes_discarded = 0
    stale_bytes = 0
    bearings_rejected = 0
    bearings_oversized = 0
    zenoh_refused = 0

    def __init__(self, mode: str) -> None:
        self.lines: list[str] = []
        self.status = type("S", (), {"mode": mode, "armed": True})()
        self.now_s = 0.0
        self.velocity_ned = np.zeros(3)

    def put(self, kind: str, *what: Any) -> None:
        self.lines.append(f"{kind} {plain(what)!r}")

    # the link
    def poll(self, now_s: float) -> object:
        self.now_s = now_s
        return ()

    def autopilot_alive(self, now_s: float, timeout_s: float = 3.0) -> bool:
        return True

    def velocity(self) -> VelocityReport | None:
        return VelocityReport(self.now_s, self.velocity_ned)

    def velocity_age_s(self, now_s: float) -> float:
        return 0.0

    def send_accel(self, accel: Any) -> None:
        self.setpoints_sent += 1
        self.put("accel", accel)

    def send_velocity(self, velocity: Any, accel: Any) -> None:
        self.setpoints_sent += 1
        self.put("velocity", velocity, accel)

    def send_stop(self) -> None:
        self.setpoints_sent += 1
        self.put("stop")

    def heading_rad(self, now_s: float) -> float | None:
        return None  # no ATTITUDE: the gimbal aims at the axis (its yaw held at the nadir)

    def send_gimbal(self, pitch: float, yaw: float) -> None:
        self.put("gimbal", pitch, yaw)

    def send_statustext(self, text: str) -> None:
        self.put("statustext", text)

    def request(self, intent: str) -> None:
        self.put("request", intent)

    # the bus
    def wait_bearings(self, after_seq: int, timeout_s: float) -> None:
        return None

    def publish_status(self, status: Any) -> None:
        self.put("status", status)

    # the flight log
    def header(self, info: dict[str, Any]) -> None:
        self.put("log_header", info)

    def tick(self, record: dict[str, Any]) -> None:
        self.put("log_tick", record)

    def event(self, event: str, **details: Any) -> None:
        self.put("log_event", event, details)

    def close(self) -> None:
        self.put("log_close")


def run_case(name: str, ticks: int) -> list[str]:
    """The outputs of one case (module docstring), one line each."""
    k, extra = CASES[name]
    with tempfile.TemporaryDirectory(prefix="homing-outputs-") as tmp:
        path = Path(tmp) / f"{name}.yaml"
        scene = write_mission(path, k, 50.0, 14550, 7447, "stacked")
        raw = yaml.safe_load(path.read_text())
        for section, keys in extra.items():
            raw.setdefault(section, {}).update(keys)
        path.write_text(yaml.safe_dump(raw, sort_keys=False))
        mission, ids = load_mission(path), scene["ids"]
    rec = Recorder(intent_mode(mission.mavlink.autopilot, "control"))
    # The stderr lines (INFO and up, as `homing fly` prints them) are outputs too.
    handler = logging.Handler()
    handler.emit = lambda r: rec.put("stderr", r.levelname, r.getMessage())  # type: ignore[method-assign]
    logger = logging.getLogger("homing")
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    logger.propagate = False
    clock = _Clock()
    app = Companion(mission, rec, rec, mono=clock, wall=clock, flight_log=rec)
    rec.header(app._log_header())
    rec.lines[0] = rec.lines[0].replace(str(path.parent), "TMP")  # the mission's file name
    rng = np.random.default_rng(17)
    _, landmarks, home, _ = geometry(k)
    centre, amp_factor, om_factor = PATHS.get(name, (tuple(OFFSET_FROM_HOME_M), 1.0, 1.0))
    start = home + np.array(centre)
    for m in range(ticks):
        clock.t += 0.02
        t = m * 0.02
        hover = 12.0 <= t < 16.0
        tp = 12.0 if hover else t - 4.0 if t >= 16.0 else t
        # x = start + A sin(omega t) per axis: the path and its velocity.
        amp = amp_factor * np.array([6.0, 5.0, 3.0])
        om = om_factor * np.array([0.25, 0.2, 0.35])
        x = start + amp * np.sin(om * tp)
        w = np.zeros(3) if hover else amp * om * np.cos(om * tp)
        rec.velocity_ned = w + rng.normal(scale=0.05, size=3)
        outage = 20.0 <= t < 22.0
        new = m % 5 in (0, 2, 3) and not outage
        if new:
            b = landmarks - x
            b /= np.linalg.norm(b, axis=1, keepdims=True)
            b = b + math.radians(NOISE_DEG) * rng.standard_normal(b.shape)
            b /= np.linalg.norm(b, axis=1, keepdims=True)
            keep = [i for i in range(k) if rng.random() > 0.05]
            dets = [Detection(ids[i], b[i]) for i in keep]
            if rng.random() < 0.05:
                dets.append(Detection("stranger", b[0]))
            app.ingest(BearingFrame(clock.t, tuple(dets)))
        app.step(new_frame=new)
    logger.removeHandler(handler)
    return rec.lines


def digest(lines: list[str]) -> str:
    return hashlib.sha256("\n".join(lines).encode()).hexdigest()


def compare(before: Path, after: Path, ticks: int) -> int:
    got = {}
    for tree in (before, after):
        env = {**os.environ, "PYTHONPATH": f"{tree.resolve()}{os.pathsep}{BENCH}"}
        out = subprocess.run([sys.executable, str(BENCH / "step_outputs.py"), "--ticks",
                              str(ticks), "--lines"], cwd=tree, env=env, check=True,
                             capture_output=True, text=True).stdout
        got[tree] = json.loads(out)
    same = True
    for name in CASES:
        a, b = got[before][name], got[after][name]
        if a == b:
            print(f"{name}: identical ({len(a)} outputs, sha256 {digest(a)[:16]})")
            continue
        same = False
        n = next((i for i, (x, y) in enumerate(zip(a, b, strict=False)) if x != y),
                 min(len(a), len(b)))
        print(f"{name}: DIFFERENT at output {n} of {len(a)} / {len(b)}")
        print(f"  before: {a[n][:400] if n < len(a) else '(none)'}")
        print(f"  after:  {b[n][:400] if n < len(b) else '(none)'}")
    print("every output identical" if same else "outputs differ")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ticks", type=int, default=1500)
    ap.add_argument("--compare", nargs=2, type=Path, metavar=("BEFORE", "AFTER"))
    ap.add_argument("--lines", action="store_true", help="every case's outputs as JSON")
    args = ap.parse_args()
    if args.compare:
        return compare(*args.compare, args.ticks)
    outs = {name: run_case(name, args.ticks) for name in CASES}
    if args.lines:
        print(json.dumps(outs))
        return 0
    for name, lines in outs.items():
        print(f"{name}: {len(lines)} outputs, sha256 {digest(lines)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
