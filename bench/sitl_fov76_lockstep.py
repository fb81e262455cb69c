"""The SITL geometry with a narrow camera, in lockstep: where the FOV safety filter acts (issue 13).

configs/worlds/sitl_arducopter.yaml (4 landmarks at a 12 m square's corners, home 12 m above
its centre, start 11.5 m away; the default mission) with a 76 deg camera instead of 100: at
home the widest landmark is 35.3 deg off the mean bearing, 2.7 deg inside the half FOV, so the
default margin (2 deg) leaves room and ``safety.enabled: auto`` is on. Flown with the
mission's gains and with twice its ``accel_gain``, each without and with the filter, noise 0
and 0.5 deg, 10 seeds: the flights ``bench/sitl_flight.py --autopilot ardupilot --fov-deg 76
[--set control.accel_gain=6.0] [--set safety.enabled=false]`` makes against ArduCopter SITL
(docs/safety.md, "Against the real autopilots").

Run: ``.venv/bin/python bench/sitl_fov76_lockstep.py`` (about a minute on one core); prints
one line per setting and noise level.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from sim.bench.batch import run_many
from sim.lockstep.engine import EpisodeSpec
from sim.lockstep.laws import TunedField
from sim.lockstep.world import load_world

ROOT = Path(__file__).resolve().parents[1]
SEEDS = 10
LAWS = {
    "mission gains": TunedField("robust", safety=False),
    "mission gains + filter": TunedField("robust", safety=True),
    "2x accel_gain": TunedField("robust", gain_scale=2.0, safety=False),
    "2x accel_gain + filter": TunedField("robust", gain_scale=2.0, safety=True),
}


def main() -> int:
    text = (ROOT / "configs" / "worlds" / "sitl_arducopter.yaml").read_text()
    assert "fov_deg: 100" in text
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "sitl_fov76.yaml"
        path.write_text(text.replace("fov_deg: 100", "fov_deg: 76"))
        world = load_world(path)
    for noise in (0.0, 0.5):
        specs = [EpisodeSpec(world=world, law=law, seed=seed, noise_deg=noise, max_time_s=120.0)
                 for law in LAWS.values() for seed in range(SEEDS)]
        metrics = run_many(specs, processes=1)
        for n, name in enumerate(LAWS):
            mm = metrics[n * SEEDS:(n + 1) * SEEDS]
            times = [m["time_to_arrival_s"] for m in mm if m["time_to_arrival_s"] is not None]
            print(f"noise {noise:g} deg  {name:24s} arrived {sum(m['arrived'] for m in mm)}/{SEEDS}"
                  f"  declared {sum(m['declared_arrived'] for m in mm)}/{SEEDS}"
                  f"  cone left in {sum(m['fov_violations'] > 0 for m in mm)}/{SEEDS}"
                  f"  filter acted in {sum(m['safety_ticks'] > 0 for m in mm)}/{SEEDS}"
                  f"  T50 {np.median(times) if times else None}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
