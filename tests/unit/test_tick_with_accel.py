"""companion.tick._with_accel (the safety filter's command in the law's step) is
``dataclasses.replace(hs, accel_ned_m_s2=accel)``: every other field carried over, whatever
fields HomingStep has (a field added to it and not to the helper fails here)."""

from __future__ import annotations

import dataclasses

import numpy as np

from companion.core.homing import HomingStep
from companion.tick import _with_accel


def test_with_accel_is_replace_with_every_field_carried() -> None:
    # A distinct object per field, so a field taken from the wrong place shows.
    values = {f.name: object() for f in dataclasses.fields(HomingStep)}
    hs = HomingStep(**values)  # type: ignore[arg-type]
    accel = np.array([0.1, -0.2, 0.3])
    got = _with_accel(hs, accel)
    want = dataclasses.replace(hs, accel_ned_m_s2=accel)
    for f in dataclasses.fields(HomingStep):
        assert getattr(got, f.name) is getattr(want, f.name), f.name
    assert got.accel_ned_m_s2 is accel
