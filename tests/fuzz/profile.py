"""Hypothesis settings of the fuzz tests: a few hundred examples in ``make test``, at least
10,000 per target with ``HOMING_FUZZ=1`` (the ``fuzz`` profile).

Each target has the same contract: a decoder given anything returns a value or raises the
documented one-line error (``RemoteProtocolError`` for the wire codecs, ``ConfigError`` for
the files); any other exception, a hang or a crash is a bug.
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

FULL = bool(os.environ.get("HOMING_FUZZ"))

_COMMON = {
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large,
                              HealthCheck.filter_too_much],
    "print_blob": True,
}
# The full run: 10,000 examples. No deadline: on a loaded machine a 5 s deadline failed a
# codec example that then passed (Flaky); a hang shows as a run that does not end.
settings.register_profile("fuzz", max_examples=10_000, deadline=None, **_COMMON)
# make test: a few hundred examples, no deadline (a loaded machine is slow, not hung).
settings.register_profile("fuzz-quick", max_examples=200, deadline=None, **_COMMON)

PROFILE = "fuzz" if FULL else "fuzz-quick"


def fuzz(quick_examples: int = 200) -> settings:
    """The settings of one fuzz target: ``quick_examples`` in make test, the profile's 10,000
    with ``HOMING_FUZZ=1``."""
    base = settings.get_profile(PROFILE)
    if FULL:
        return base
    return settings(base, max_examples=quick_examples)
