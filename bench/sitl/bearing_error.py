"""The bearings the companion flew on against the truth, for a finished ``bench/sitl_flight.py`` run.

``python -m bench.sitl.bearing_error OUT/run-1 [OUT/run-2 ...]``: for every tick of the
companion's flight log (``flight.jsonl``) that carries ``measured`` bearings, the angle
between each and the true bearing from the truth position at the tick's time (``samples.json.gz``:
NED about the takeoff point, interpolated) to the scenario's landmark (``summary.json``).
Printed per run: p50 / p99 / max in degrees over all ticks, and over the ticks at a true
speed under 0.1 m/s (where a frame's age does not move the bearing). The error includes the
frame's age (capture to tick) times the motion; the still figure is the camera chain's own.
"""

from __future__ import annotations

import gzip
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from bench.sitl.truth import interp_rows


def bearing_errors_deg(ticks: list[tuple[float, dict[str, list[float]]]], truth: np.ndarray,
                       landmarks: dict[str, list[float]]) -> tuple[np.ndarray, np.ndarray]:
    """(errors in degrees, true speed at each error's tick) for ticks of (UNIX s, {id: unit
    NED bearing}) against ``truth`` rows (t, n, e, d, vn, ve, vd)."""
    errs: list[float] = []
    speeds: list[float] = []
    t = truth[:, 0]
    for ti, measured in ticks:
        if not t[0] <= ti <= t[-1]:
            continue
        row = interp_rows(np.array([ti]), t, truth[:, 1:7])[0]
        pos, speed = row[:3], float(np.linalg.norm(row[3:6]))
        for lid, b in measured.items():
            ray = np.asarray(landmarks[lid], dtype=np.float64) - pos
            ray /= np.linalg.norm(ray)
            cos = float(np.clip(np.dot(np.asarray(b) / np.linalg.norm(b), ray), -1.0, 1.0))
            errs.append(float(np.degrees(np.arccos(cos))))
            speeds.append(speed)
    return np.asarray(errs), np.asarray(speeds)


def run_errors(run_dir: Path) -> dict[str, Any]:
    """The figures of one run folder (module docstring)."""
    summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    landmarks = summary["scenario"]["landmarks"]
    with gzip.open(run_dir / "samples.json.gz", "rt", encoding="utf-8") as fh:
        truth = np.asarray(json.load(fh)["truth"], dtype=np.float64)
    ticks = []
    with (run_dir / "flight.jsonl").open(encoding="utf-8") as fh:
        for line in fh:
            rec = json.loads(line)
            if rec.get("kind") == "tick" and rec.get("measured") and rec.get("state") == "HOMING":
                ticks.append((float(rec["t"]), rec["measured"]))
    errs, speeds = bearing_errors_deg(ticks, truth, landmarks)

    def stats(x: np.ndarray) -> dict[str, float | int | None]:
        if len(x) == 0:
            return {"n": 0, "p50": None, "p99": None, "max": None}
        return {"n": len(x), "p50": round(float(np.percentile(x, 50)), 3),
                "p99": round(float(np.percentile(x, 99)), 3), "max": round(float(x.max()), 3)}

    return {"run": str(run_dir), "all": stats(errs), "still": stats(errs[speeds < 0.1])}


def main(argv: list[str] | None = None) -> int:
    for arg in argv if argv is not None else sys.argv[1:]:
        print(json.dumps(run_errors(Path(arg))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
