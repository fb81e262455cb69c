"""Benchmark: faster gains with the FOV safety filter on the standard bench's starts (issue 13,
section 3: T50 at most 3x the floor, 100 % arrival, zero cone violations).

Run: ``.venv/bin/python bench/fast_sweep.py [--starts N] [--settings G:D[:sf],...]
[--bench configs/bench/standard.yaml] [--out bench/results/fast_sweep.txt]``.
Nothing is asserted.

Every setting flies the same episodes: the bench file's worlds, its first ``--starts``
seeded starts per world, its noise levels and dropouts, with the seeds the bench gives
them (common random numbers across settings), the robust field
(:class:`sim.lockstep.laws.TunedField`, preset ``robust``) with ``accel_gain`` G and
``damping`` D (per second): ``m`` the world's mission's, ``xK`` K times the mission's, a
number that value (the paper's worlds fly the paper's mission, gain 1 and damping 1, the
others the default mission's 3 and 1.2/s, so scales keep each world's own balance); and
the safety filter on (``sf``) or off; ``noguard`` flies the field without its FOV guard
(the ``robust-noguard`` ablation), e.g. ``m:m:noguard:sf``; ``tN`` flies
``field.tangential_gain`` N and ``aN`` ``control.max_accel`` N m/s^2 (the floor stays the
mission's), e.g. ``x3:x1.7:sf:t6``. One table row per
setting and noise level (``sim.bench.table``: arrival, FOV violations, T50 and
T/floor, peak speed, acceleration and tilt, share of episodes where the filter acted).
Unicycle worlds are flown without the filter (the engines apply it to acceleration-
commanded vehicles only). With a bench that computes recoverability
(``--bench configs/bench/harsh.yaml``) the rows split the violations by it.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path

from sim.bench.batch import run_many
from sim.bench.command import load_bench, machine
from sim.bench.table import format_table, summarise
from sim.lockstep.laws import TunedField

DEFAULT_SETTINGS = "m:m,m:m:sf,x2:m:sf,x2:x1.4:sf,x3:x1.7:sf,x4:x2:sf"


def _value(text: str) -> tuple[float | None, float | None]:
    """``m``: the mission's (None, None); ``xK``: K times the mission's (None, K); a number:
    that value (value, None)."""
    if text == "m":
        return None, None
    if text.startswith("x"):
        return None, float(text[1:])
    return float(text), None


def _parse(text: str) -> list[tuple[str, TunedField]]:
    out = []
    for item in text.split(","):
        parts = item.strip().split(":")
        gain, gain_scale = _value(parts[0])
        damping, damping_scale = _value(parts[1])
        flags = parts[2:]
        filtered = "sf" in flags
        preset = "robust-noguard" if "noguard" in flags else "robust"
        # tN: field.tangential_gain N; aN: control.max_accel N m/s^2 (else the mission's)
        tangential = next((float(f[1:]) for f in flags if f[:1] == "t" and f[1:2].isdigit()),
                          None)
        max_accel = next((float(f[1:]) for f in flags if f[:1] == "a" and f[1:2].isdigit()),
                         None)
        name = (f"g{parts[0]} d{parts[1]}{' noguard' if preset != 'robust' else ''}"
                f"{f' t{tangential:g}' if tangential is not None else ''}"
                f"{f' a{max_accel:g}' if max_accel is not None else ''}"
                f"{' +sf' if filtered else ''}")
        out.append((name, TunedField(preset, accel_gain=gain, damping_per_s=damping,
                                     gain_scale=gain_scale, damping_scale=damping_scale,
                                     safety=filtered, tangential_gain=tangential,
                                     max_accel_m_s2=max_accel)))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bench", default="configs/bench/standard.yaml")
    ap.add_argument("--starts", type=int, default=10)
    ap.add_argument("--settings", default=DEFAULT_SETTINGS)
    ap.add_argument("--processes", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default="bench/results/fast_sweep.txt")
    args = ap.parse_args()
    bench = load_bench(args.bench, args.starts)
    # A bench with recoverability (the harsh one) labels its starts, so that the rows split
    # the violations by it (sim.bench.table).
    # With recoverability_camera: tracked, also per episode on the camera as built.
    labels = None
    tracked = None
    if bench.file.recoverability:
        verdicts = bench.recoveries(args.processes)
        labels = {key: r.margin_deg for key, r in verdicts.items()}
        if bench.file.recoverability_camera == "tracked":
            tracked = bench.tracked_labels(verdicts, args.processes)
    base = [(spec, case) for spec, case in bench.cases(labels, tracked)
            if case.controller == "robust"]
    settings = _parse(args.settings)
    specs = []
    cases = []
    for name, law in settings:
        for spec, case in base:
            specs.append(dataclasses.replace(spec, law=law))
            cases.append(dataclasses.replace(case, controller=name))
    t0 = time.perf_counter()
    metrics = run_many(specs, processes=args.processes)
    wall = time.perf_counter() - t0
    rows = summarise(cases, metrics, [name for name, _ in settings])
    m = machine()
    head = (f"# bench/fast_sweep.py --bench {args.bench} --starts {args.starts} --settings "
            f"{args.settings}: {len(specs)} episodes ({len(base)} a setting), wall {wall:.0f} s, "
            f"{m['processor']}, {m['cpu_count']} cores, load average "
            f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    text = head + "\n" + format_table(rows)
    print(text)
    Path(args.out).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
