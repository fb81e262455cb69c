"""Fly ``homing fly`` against a real autopilot's SITL and measure it (issue 10, part 4).

Run (from the repository, with its ``.venv``)::

    .venv/bin/python bench/sitl_flight.py --autopilot ardupilot --launch --json out.json
    .venv/bin/python bench/sitl_flight.py --autopilot px4 --launch --plot px4.png
    .venv/bin/python bench/sitl_flight.py --autopilot ardupilot --connect \\
        --set control.damping=1.0 --noise-deg 0.5

Not part of ``make test``: a run takes 3-6 minutes of wall time and needs the SITL builds of
``docs/sitl.md`` (outside the repository). Nothing is asserted; the figures are printed,
written with ``--json`` and drawn with ``--plot``. The work is done by the package
:mod:`bench.sitl` (one module a job, listed in its docstring); the exit status is
:func:`bench.sitl.cli.main`'s.
"""

from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from bench.sitl.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
