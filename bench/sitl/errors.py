"""The one error of the SITL flight's set-up (exit status 3 of ``bench/sitl_flight.py``)."""

from __future__ import annotations


class SetupError(RuntimeError):
    """A step before the homing phase did not complete (time-out, refusal, dead SITL)."""
