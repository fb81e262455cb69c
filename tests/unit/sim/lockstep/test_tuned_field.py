"""TunedField: the sweep's law factory applies exactly the overrides it names, and pickles."""

from __future__ import annotations

import pickle

import numpy as np

from companion.core.homing import HomingLaw, HomingParams
from companion.core.types import TrackedBearings
from sim.lockstep.laws import TunedField, field_law


def _params() -> HomingParams:
    home = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    home = home + 0.5
    home /= np.linalg.norm(home, axis=1, keepdims=True)
    return HomingParams(landmark_ids=("a", "b", "c"), home_bearings=home,
                        fov_rad=np.radians(120.0), eps=0.05)


def test_overrides_reach_the_law_and_nothing_else_changes() -> None:
    base = _params()
    law = TunedField("paper", accel_gain=1.5, damping_per_s=0.7, guard_margin=0.02)(base)
    assert isinstance(law, HomingLaw)
    p = law.params
    assert (p.gains.accel_gain, p.gains.damping_per_s, p.guard_margin) == (1.5, 0.7, 0.02)
    assert (p.terminal, p.range_proxy) == ("paper", "min")
    assert p.gains.max_accel_m_s2 == base.gains.max_accel_m_s2
    assert p.gains.max_speed_m_s == base.gains.max_speed_m_s


def test_no_override_is_the_preset_itself() -> None:
    base = _params()
    tuned = TunedField("robust")(base)
    plain = field_law("robust")(base)
    assert isinstance(tuned, HomingLaw) and isinstance(plain, HomingLaw)
    assert tuned.params == plain.params


def test_gain_changes_the_setpoint_as_the_double_integrator_says() -> None:
    base = _params()
    u = base.home_bearings + np.array([0.05, -0.03, 0.02])
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    tracked = TrackedBearings(stamp_s=0.0, landmark_ids=base.landmark_ids, bearings_ned=u)
    vel = np.zeros(3)
    slow = TunedField("robust", accel_gain=0.5)(base).step(tracked, vel)
    fast = TunedField("robust", accel_gain=1.0)(base).step(tracked, vel)
    assert slow.accel_ned_m_s2 is not None and fast.accel_ned_m_s2 is not None
    np.testing.assert_allclose(fast.accel_ned_m_s2, 2.0 * slow.accel_ned_m_s2, rtol=1e-12)


def test_pickles_for_worker_processes() -> None:
    t = TunedField("robust", accel_gain=2.0, damping_per_s=1.0, guard_margin=0.0)
    assert pickle.loads(pickle.dumps(t)) == t


def test_noguard_ablation_is_robust_with_the_repel_branch_deleted() -> None:
    """``robust-noguard`` differs from ``robust`` only where the guard acts: at bearings where a
    pair is wider than at home by more than the margin (delta_min < -0.01) it keeps pulling
    with the mean's sign, the branch ``if delta_min >= -m`` made always true."""
    base = _params()
    guarded = field_law("robust")(base)
    bare = field_law("robust-noguard")(base)
    assert isinstance(guarded, HomingLaw) and isinstance(bare, HomingLaw)
    assert (bare.params.terminal, bare.params.range_proxy) == ("linear", "mean")
    # One pair opened by 0.2 rad, the third bearing pulled in: delta_min << 0 < mean delta.
    u = base.home_bearings.copy()
    u[0] = u[0] + 0.25 * (u[0] - u[1])
    u[2] = u[2] + 0.6 * (u[0] + u[1] - 2 * u[2]) / 2
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    tracked = TrackedBearings(stamp_s=0.0, landmark_ids=base.landmark_ids, bearings_ned=u)
    g = guarded.step(tracked, np.zeros(3)).field
    b = bare.step(tracked, np.zeros(3)).field
    assert g is not None and b is not None
    assert g.delta_min < -0.01 < 0.0 < g.delta_range
    assert g.s < 0.0 < b.s  # the guard repels; without it the mean pulls on
    u = base.home_bearings + np.array([0.004, -0.002, 0.001])
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    near = TrackedBearings(stamp_s=0.0, landmark_ids=base.landmark_ids, bearings_ned=u)
    g_near = guarded.step(near, np.zeros(3))
    assert g_near.field is not None and g_near.field.delta_min >= -0.01
    np.testing.assert_array_equal(g_near.accel_ned_m_s2, bare.step(near, np.zeros(3)).accel_ned_m_s2)


def test_scales_multiply_the_missions_gains_and_the_safety_choice_follows_the_preset() -> None:
    from dataclasses import replace  # noqa: PLC0415

    from companion.core.safety import SafetyParams  # noqa: PLC0415

    base = _params()
    base = replace(base, gains=replace(base.gains, accel_gain=2.0, damping_per_s=1.5))
    p = TunedField("robust", gain_scale=3.0, damping_scale=2.0).params(base)
    assert (p.gains.accel_gain, p.gains.damping_per_s) == (6.0, 3.0)
    mission = SafetyParams(enabled=False, reaction_s=0.4)
    assert TunedField("robust").safety_for(mission) is None
    on = TunedField("robust+safety").safety_for(mission)
    assert on is not None and on.enabled and on.reaction_s == 0.4
    assert TunedField("robust+safety", safety=False).safety_for(mission) is None
    assert TunedField("mission").safety_for(mission) is None
    assert TunedField("mission").safety_for(replace(mission, enabled=True)) is not None
    assert pickle.loads(pickle.dumps(TunedField("robust", safety=True, damping_scale=2.0))) == \
        TunedField("robust", safety=True, damping_scale=2.0)
