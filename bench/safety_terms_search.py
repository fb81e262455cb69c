"""Which closed-loop episodes need each part of the safety filter's model (issue 13).

Flies the episodes of tests/closed_loop/test_safety_terms.py, and more seeds of the dive,
with the full filter and with one part of its model dropped at a time (patched here, in this
process, before the episodes fork to the workers; the package is not changed):

- ``no looming``: the looming term 2 rho (u . w) u' of u'' (the cone constraint's terms are
  evaluated with a zero velocity, the only place the velocity enters them);
- ``no lag compensation``: the tracker-lag observers report no lag (w_f = w, e = 0);
- ``no recovery gain``: ``recovery_gain_per_s`` = ``gain_per_s``.

Prints, per episode, frames out of the cone and the peak speed. Run:
``.venv/bin/python bench/safety_terms_search.py [--seeds 8]`` (about 1 min on 2 cores).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import companion.core.safety as safety
from companion.core.safety import SafetyParams
from sim.bench.batch import run_many
from sim.lockstep.laws import TunedField

# The episodes are the closed-loop test's own: put the repository on the path so that
# `.venv/bin/python bench/safety_terms_search.py` finds the tests package (as documented).
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.closed_loop.test_safety_terms import Dive, _dive, _recovery


def _no_looming() -> Callable[[], None]:
    orig = safety._cone_terms

    def cone(u: Any, rates: Any, mask: Any, rho: Any, w: Any, c: Any, s: Any) -> Any:
        return orig(u, rates, mask, rho, np.zeros_like(w), c, s)

    safety._cone_terms = cone  # type: ignore[assignment]

    def undo() -> None:
        safety._cone_terms = orig  # type: ignore[assignment]

    return undo


def _no_lag() -> Callable[[], None]:
    orig = safety.lag_update_batch

    def lag(err: Any, lagged: Any, dt: Any, lag_s: Any, mask: Any, w: Any) -> Any:
        return np.zeros_like(err), np.broadcast_to(w[..., None, :], lagged.shape).copy()

    safety.lag_update_batch = lag  # type: ignore[assignment]

    def undo() -> None:
        safety.lag_update_batch = orig  # type: ignore[assignment]

    return undo


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8, help="dive seeds 0..N-1")
    args = ap.parse_args()
    base = SafetyParams()
    slow = dataclasses.replace(base, recovery_gain_per_s=base.gain_per_s)
    variants: list[tuple[str, Callable[[], Callable[[], None]] | None, SafetyParams]] = [
        ("full", None, base), ("no looming", _no_looming, base),
        ("no lag compensation", _no_lag, base), ("no recovery gain", None, slow)]
    for name, patch, params in variants:
        undo = patch() if patch is not None else None
        specs = [_dive(seed, Dive(params)) for seed in range(args.seeds)]
        specs.append(_recovery(TunedField("robust-noguard", safety=True, safety_params=params)))
        ms = run_many(specs, processes=2)
        if undo is not None:
            undo()
        dives = ", ".join(f"{seed}: {m['fov_violations']}" for seed, m in enumerate(ms[:-1]))
        print(f"{name:20s} dive frames out by seed {{{dives}}}; peak speed "
              f"{min(m['max_speed_mps'] for m in ms[:-1]):.1f}-"
              f"{max(m['max_speed_mps'] for m in ms[:-1]):.1f} m/s; near_coincident start 5 "
              f"(no guard): {ms[-1]['fov_violations']} frames out, arrived {ms[-1]['arrived']}",
              flush=True)


if __name__ == "__main__":
    main()
