"""The gimbal axis on demand: ``HomingLaw.step(aim=False)`` then ``aim_axis()`` gives what
``step(aim=True)`` gives in ``gimbal_axis_ned``, and the rest of the step is unchanged, so a
loop may compute the aim at the gimbal's rate only (``homing fly`` does).

Random sequences of tracked subsets (landmarks lost and found again, one hidden from the start
so the acquisition window applies), both aim rules, 2-D and 3-D. Exact equality: the same
code runs on the same memory.
"""

from __future__ import annotations

import numpy as np
import pytest

from companion.core.homing import HomingLaw, HomingParams
from companion.core.types import TrackedBearings


def _law(home: np.ndarray, aim: str) -> HomingLaw:
    ids = tuple(f"L{i}" for i in range(len(home)))
    return HomingLaw(HomingParams(landmark_ids=ids, home_bearings=home,
                                  fov_rad=np.radians(100.0), eps=0.05, aim=aim))  # type: ignore[arg-type]


@pytest.mark.parametrize("aim", ["mean", "enclosing"])
@pytest.mark.parametrize("d", [2, 3])
def test_aim_on_demand_equals_the_aim_of_the_step(aim: str, d: int) -> None:
    rng = np.random.default_rng(5 + d)
    k = 5
    centre = np.zeros(d)
    centre[-1] = 1.0
    home = centre + rng.normal(scale=0.3, size=(k, d))
    home /= np.linalg.norm(home, axis=1)[:, None]
    every, on_demand = _law(home, aim), _law(home, aim)
    assert on_demand.aim_axis() is None
    ids = every.params.landmark_ids
    axes = 0
    for n in range(120):
        t = 0.02 * n
        keep = rng.random(k) < 0.75
        if n < 60:
            keep[-1] = False  # hidden from the start: the acquisition window applies
        rows = np.flatnonzero(keep)
        u = centre + rng.normal(scale=0.3, size=(k, d))
        u /= np.linalg.norm(u, axis=1)[:, None]
        tracked = TrackedBearings(stamp_s=t, landmark_ids=tuple(ids[r] for r in rows),
                                  bearings_ned=u[rows])
        velocity = rng.normal(size=d)
        a = every.step(tracked, velocity)
        b = on_demand.step(tracked, velocity, aim=False)
        assert b.gimbal_axis_ned is None
        got = on_demand.aim_axis()
        assert (got is None) is (a.gimbal_axis_ned is None), n
        if got is not None and a.gimbal_axis_ned is not None:
            np.testing.assert_array_equal(got, a.gimbal_axis_ned)
            axes += 1
        assert (a.accel_ned_m_s2 is None) is (b.accel_ned_m_s2 is None)
        if a.accel_ned_m_s2 is not None and b.accel_ned_m_s2 is not None:
            np.testing.assert_array_equal(a.accel_ned_m_s2, b.accel_ned_m_s2)
        assert (a.visible_ids, a.arrival_condition) == (b.visible_ids, b.arrival_condition)
    assert 20 < axes < 120  # both None (acquiring) and defined axes were compared
