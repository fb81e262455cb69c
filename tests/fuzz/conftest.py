"""Fuzz targets (tests/fuzz): the settings profiles ``fuzz`` and ``fuzz-quick`` are registered
by :mod:`tests.fuzz.profile` (``HOMING_FUZZ=1`` selects ``fuzz``, 10,000 examples a target)."""

from tests.fuzz import profile  # noqa: F401  (registers the profiles)
