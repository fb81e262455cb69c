"""``bench/sitl_flight.py``: fly ``homing fly`` against a real autopilot's SITL and measure it.

One run (docs/sitl.md), every socket on 127.0.0.1 (docs/interfaces.md, network rule), one module a job:

- :mod:`~bench.sitl.launch`: the SITLs (``--launch`` starts one with its launcher in a fresh
  run directory and kills it at the end; ``--connect`` flies one that runs already), renice;
- :mod:`~bench.sitl.link`: the pilot's MAVLink links (GCS link, PX4 SIH's truth link);
- :mod:`~bench.sitl.pilot`: the ground-station user's procedures for ArduCopter and PX4;
- :mod:`~bench.sitl.truth`: the simulator's truth and its geodetic -> NED conversions;
- :mod:`~bench.sitl.camera`: the virtual landmarks' bearings, published on Zenoh;
- :mod:`~bench.sitl.companion`: ``homing fly`` as a process, and its status;
- :mod:`~bench.sitl.scenario`: the scenario (a world) and the companion's mission;
- :mod:`~bench.sitl.flight`: the run itself (set-up, hand-over, the homing phase);
- :mod:`~bench.sitl.measure`, :mod:`~bench.sitl.report`: the measures, the summary, the files;
- :mod:`~bench.sitl.cli`: the options, the exit status.
"""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
"""The repository: the companion runs from it, the scenario's relative paths resolve against it."""
