"""Fuzz targets (tests/fuzz): the settings profiles ``fuzz`` and ``fuzz-quick`` are registered
by :mod:`tests.fuzz.profile` (``HOMING_FUZZ=1`` selects ``fuzz``, 10,000 examples a target).

With ``HOMING_FUZZ=1`` each target gets an hour of pytest-timeout instead of the suite's 300 s
(10,000 examples take 1-6 minutes a target on a loaded 2-core machine): the timeout is still
the hang detector, at the size of the run.
"""

from __future__ import annotations

import pytest

from tests.fuzz import profile

FULL_TIMEOUT_S = 3600


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    if profile.FULL:
        for item in items:
            if item.nodeid.startswith("tests/fuzz/"):
                item.add_marker(pytest.mark.timeout(FULL_TIMEOUT_S))
