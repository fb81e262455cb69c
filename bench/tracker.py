"""Benchmark: tracked vs raw bearing error on a moving vehicle (issue 4, section 3).

Run: ``.venv/bin/python bench/tracker.py [--seeds N]``. A camera (``sim.camera.bearing_camera``,
30 Hz, 0.5 deg per-axis noise, 2 % dropouts, 20 ms latency) looks down at 4
landmarks from a vehicle flying 10-18 m above them, on two trajectories:

- ``circle``: radius 12 m at 14 m height (centripetal 2.1 m/s^2 at 5 m/s);
- ``figure8``: 16 m x 4 m, bobbing 10-18 m; peak acceleration speed^2 / 8
  (3.1 m/s^2 at 5 m/s, the mission's ``control.max_accel``), the hard case.

For every landmark and frame it compares, with the true bearing (angles in
degrees, RMS over frames after the first second, landmarks and seeds):

- ``raw``: the measurement at its capture time;
- ``trk``: the tracker's estimate at the capture time, just after the update;
- ``raw@ctl`` and ``trk@ctl``: at the control time, capture + latency (the raw
  bearing is simply stale there; the tracker predicts).

The goal: tracked RMS at most half the raw RMS. Prints a table; asserts nothing.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

import numpy as np

from companion.core.measurement import bearings_from
from companion.core.tracker import BearingTracker
from sim.camera.bearing_camera import Camera, CameraParams

LANDMARKS = np.array([[5.0, -8.0, 0.0], [4.0, 9.0, 0.0], [-10.0, 1.0, 0.0], [2.0, 2.0, 0.0]])
IDS = ("A", "B", "C", "D")
RATE_HZ = 30.0
NOISE_DEG = 0.5
LATENCY_S = 0.02
DURATION_S = 20.0

Trajectory = Callable[[float, float], np.ndarray]


def circle(t_s: float, speed_m_s: float) -> np.ndarray:
    """Circle of radius 12 m, 14 m up, at ``speed_m_s``; NED metres."""
    w = speed_m_s / 12.0
    return np.array([12.0 * math.cos(w * t_s), 12.0 * math.sin(w * t_s), -14.0])


def figure8(t_s: float, speed_m_s: float) -> np.ndarray:
    """Figure-of-eight 16 m x 4 m at up to ``speed_m_s``, bobbing 10-18 m up; NED metres."""
    w = speed_m_s / 8.0
    down = -14.0 + 4.0 * math.sin(0.3 * w * t_s)
    return np.array([8.0 * math.sin(w * t_s), 2.0 * math.sin(2 * w * t_s), down])


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between unit vectors, degrees."""
    return math.degrees(math.acos(min(1.0, max(-1.0, float(a @ b)))))


def run(path: Trajectory, speed_m_s: float, seed: int) -> tuple[dict[str, list[float]], int]:
    """One 20 s flight; squared errors per kind, and the tracker's gated-out count."""
    rng = np.random.default_rng(seed)
    params = CameraParams(fov_rad=math.radians(170.0), rate_hz=RATE_HZ,
                          noise_rad=math.radians(NOISE_DEG), dropout=0.02, latency_s=LATENCY_S)
    cam = Camera(params, IDS, LANDMARKS, rng)
    tracker = BearingTracker(IDS, noise_deg=NOISE_DEG, hold_s=0.3)
    err: dict[str, list[float]] = {k: [] for k in ("raw", "trk", "raw@ctl", "trk@ctl")}
    axis = np.array([0.0, 0.0, 1.0])
    for n in range(int(DURATION_S * RATE_HZ)):
        t = n / RATE_HZ
        frame = cam.capture(t, path(t, speed_m_s), axis)
        tracker.update(frame)
        if t < 1.0:
            continue
        truth = dict(zip(IDS, bearings_from(path(t, speed_m_s), LANDMARKS), strict=True))
        later = dict(zip(IDS, bearings_from(path(t + LATENCY_S, speed_m_s), LANDMARKS),
                         strict=True))
        now = dict(zip(*_rows(tracker, t), strict=True))
        ctl = dict(zip(*_rows(tracker, t + LATENCY_S), strict=True))
        for det in frame.detections:
            lid = det.landmark_id
            if lid in now and lid in ctl:
                err["raw"].append(angle_deg(det.bearing_ned, truth[lid]) ** 2)
                err["raw@ctl"].append(angle_deg(det.bearing_ned, later[lid]) ** 2)
                err["trk"].append(angle_deg(now[lid], truth[lid]) ** 2)
                err["trk@ctl"].append(angle_deg(ctl[lid], later[lid]) ** 2)
    return err, tracker.gated_out


def _rows(tracker: BearingTracker, t_s: float) -> tuple[tuple[str, ...], list[np.ndarray]]:
    est = tracker.estimate(t_s)
    return est.landmark_ids, list(est.bearings_ned)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args()
    print(f"command: .venv/bin/python bench/tracker.py --seeds {args.seeds}")
    print(f"camera {RATE_HZ:g} Hz, noise {NOISE_DEG} deg/axis, latency {LATENCY_S * 1e3:g} ms, "
          f"{DURATION_S:g} s x {args.seeds} seeds; RMS angle errors in deg; goal ratio <= 0.5")
    head = ("path", "speed", "raw", "trk", "ratio", "raw@ctl", "trk@ctl", "ratio", "gated")
    print("".join(f"{h:>9}" for h in head))
    for name, path in (("circle", circle), ("figure8", figure8)):
        for speed in (0.0, 1.0, 2.5, 5.0):
            acc: dict[str, list[float]] = {}
            gated = 0
            for seed in range(args.seeds):
                err, g = run(path, speed, seed)
                gated += g
                for k, v in err.items():
                    acc.setdefault(k, []).extend(v)
            rms = {k: math.sqrt(sum(v) / len(v)) for k, v in acc.items()}
            cells = [f"{name:>9}", f"{speed:>9.1f}"] + [
                f"{x:>9.3f}"
                for x in (rms["raw"], rms["trk"], rms["trk"] / rms["raw"], rms["raw@ctl"],
                          rms["trk@ctl"], rms["trk@ctl"] / rms["raw@ctl"])
            ]
            print("".join(cells) + f"{gated:>9d}")


if __name__ == "__main__":
    main()
