"""Where a SITL series' hand-over drift happens, from its runs' samples.json.gz (truth).

    .venv/bin/python -m bench.sitl.handover OUT [OUT ...]

OUT is a ``bench/sitl_flight.py --out`` folder (its ``run-N`` folders, or ``run/run-N``).
Per run, the true motion (m) from the declaration to DONE (ARRIVED: the companion's stop),
from DONE to the autopilot's first mode after the declaration other than the control mode
(the hand-over confirmed), and in the 3 s after it (the autopilot's own hold); the error from
home (m) at the declaration, the confirmation and 3 s later; the summary's final error (at the
bench's end of homing); the reported-minus-true speed at the declaration (m/s). Then each
series' ranges. Home is the world's (world.yaml in the run folder).
"""

from __future__ import annotations

import gzip
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml

WATCH_S = 3.0
"""The autopilot's own hold watched for this long after the confirmation (s)."""


def _at(t: float, rows: np.ndarray, cols: slice) -> np.ndarray:
    return np.array([np.interp(t, rows[:, 0], rows[:, i]) for i in range(cols.start, cols.stop)])


def split(run: Path) -> dict[str, float] | None:
    """The figures of one run (see the module docstring); None without a declaration."""
    d = json.loads(gzip.decompress((run / "samples.json.gz").read_bytes()))
    tr, lp = np.array(d["truth"]), np.array(d["local_position_ned"])
    home = np.array(yaml.safe_load((run / "world.yaml").read_text())["home"], dtype=float)
    st: list[dict[str, Any]] = d["status"]
    t0 = next((s["t"] for s in st if s["state"] == "HOMING"), None)
    td = next((s["t"] for s in st if s.get("declared") or s["state"] == "ARRIVED"), None)
    tdone = next((s["t"] for s in st if s["state"] == "DONE"), None)
    if t0 is None or td is None or tdone is None:
        return None
    control = next((m[1] for m in d["modes"] if m[0] <= td and m[1] in ("OFFBOARD", "GUIDED")),
                   "OFFBOARD")
    tc = next((m[0] for m in d["modes"] if m[0] >= td and m[1] != control), None)
    if tc is None:
        return None
    summary = json.loads((run / "summary.json").read_text())

    def pos(t: float) -> np.ndarray:
        return _at(t, tr, slice(1, 4))

    def err(t: float) -> float:
        return float(np.linalg.norm(pos(t) - home))

    def moved(a: float, b: float) -> float:
        return float(np.linalg.norm(pos(b) - pos(a)))

    bias = _at(td, lp, slice(4, 7)) - _at(td, tr, slice(4, 7))
    return {"arrived_s": tdone - td, "moved_arrived_m": moved(td, tdone),
            "wait_s": tc - tdone, "moved_wait_m": moved(tdone, tc),
            "moved_before_m": moved(td, tc), "moved_hold_m": moved(tc, tc + WATCH_S),
            "error_declared_m": err(td), "error_confirmed_m": err(tc),
            "error_hold_m": err(tc + WATCH_S),
            "final_error_m": float(summary["metrics"].get("final_error_m") or np.nan),
            "report_error_m_s": float(np.linalg.norm(bias))}


def main(argv: list[str]) -> int:
    for out in argv:
        runs = sorted(Path(out).glob("run-*")) or sorted(Path(out).glob("run/run-*"))
        rows = []
        for run in runs:
            r = split(run)
            print(f"{run}: " + ("no declaration or hand-over" if r is None else
                                " ".join(f"{k} {v:.2f}" for k, v in r.items())))
            if r is not None:
                rows.append(r)
        if rows:
            print(f"{out} ({len(rows)} runs): " + " ".join(
                f"{k} {min(r[k] for r in rows):.2f}-{max(r[k] for r in rows):.2f}"
                for k in rows[0]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
