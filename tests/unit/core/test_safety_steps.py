"""The safety filter's step and its reports (companion.core.safety): ``SafetyFilter`` and the
cases where ``safety_filter_batch`` does not apply.

A still vehicle makes the reports checkable from the geometry alone: with no velocity the
rates are 0, so h' = 0, hb_c = h_c and the composite barrier is the soft minimum of the h_c,
whatever the range estimates (which only scale the gain B); h_c comes from the landmark
positions as (cos angle - cos limit) / sin limit. The range estimates' steps are checked
against the prediction rho + rho^2 (u . w) dt worked by hand.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from companion.core.safety import (
    SafetyFilter,
    SafetyParams,
    constraint_terms,
    safety_filter_batch,
)
from companion.core.types import FloatArray, TrackedBearings

FOV = math.radians(100.0)
IDS = ("A", "B", "C", "D")
LANDMARKS = np.array([[6.0, 1.0, 0.0], [-3.0, 5.0, 0.5], [-2.0, -6.0, -0.5], [4.0, -4.0, 0.2]])
X_EDGE = np.array([1.0, 0.0, -7.5])  # 0.9 deg inside the cone's margin; B the widest bearing


def _bearings(x: FloatArray, lm: FloatArray = LANDMARKS) -> FloatArray:
    d = np.asarray(lm - x, dtype=np.float64)
    return np.asarray(d / np.linalg.norm(d, axis=1)[:, None], dtype=np.float64)


def _h(u: FloatArray, constraint: str, margin: float) -> FloatArray:
    if constraint == "cone":
        lim = FOV / 2 - margin
        cos = u @ _unit_mean(u)
    else:
        lim = FOV - margin
        i, j = np.triu_indices(len(u), 1)
        cos = np.sum(u[i] * u[j], axis=1)
    return np.asarray((cos - math.cos(lim)) / math.sin(lim), dtype=np.float64)


def _unit_mean(u: FloatArray) -> FloatArray:
    return np.asarray(u.sum(axis=0) / np.linalg.norm(u.sum(axis=0)), dtype=np.float64)


def _softmin(h: np.ndarray, kappa: float) -> float:
    return float(-np.log(np.sum(np.exp(-kappa * h))) / kappa)


def _tracked(t: float, u: np.ndarray, ids: tuple[str, ...] = IDS, rates: bool = True,
             lag: bool = True) -> TrackedBearings:
    n = len(ids)
    return TrackedBearings(stamp_s=t, landmark_ids=ids, bearings_ned=u,
                           rates_ned=np.zeros((n, 3)) if rates else None,
                           rate_sigma=np.full(n, 0.01) if rates else None,
                           rate_lag_s=np.full(n, 0.2) if lag else None)


def test_still_vehicle_reports_the_geometry() -> None:
    u = _bearings(X_EDGE)
    for constraint, names in (("cone", IDS), ("pairwise", ("A-B", "A-C", "A-D", "B-C", "B-D", "C-D"))):
        p = SafetyParams(constraint=constraint, smoothing_rad=math.radians(3.0))  # type: ignore[arg-type]
        h = _h(u, constraint, p.margin_rad)
        sf = SafetyFilter(p, IDS, 3, FOV, 3.0)
        step = sf.step_tracked(_tracked(0.0, u), np.zeros(3), np.array([0.0, 0.0, 1.0]))
        assert step.barrier_deg is not None and step.margin_deg is not None
        np.testing.assert_allclose(step.barrier_deg, math.degrees(_softmin(h, 1 / p.smoothing_rad)),
                                   rtol=1e-9)
        np.testing.assert_allclose(step.margin_deg, math.degrees(float(h.min())), rtol=1e-9)
        assert step.worst == names[int(np.argmin(h))]
        assert 0.0 < step.margin_deg < 30.0  # inside, near the cone's edge
        assert not step.infeasible


def test_push_out_of_the_cone_is_corrected_and_reported() -> None:
    # Inside the margin band (H < 0) at rest, pushed further out along the widest bearing's
    # direction away from the mean: the filter acts, within the limit.
    x = np.array([3.0, 0.0, -5.0])
    u = _bearings(x)
    p = SafetyParams()
    assert float(_h(u, "cone", p.margin_rad).min()) < 0
    out = -(u.sum(axis=0) / np.linalg.norm(u.sum(axis=0)))  # toward the landmarks' plane
    push = 2.0 * out
    sf = SafetyFilter(p, IDS, 3, FOV, 3.0)
    step = sf.step_tracked(_tracked(0.0, u), np.zeros(3), push)
    assert step.accel_ned_m_s2 is not None
    assert step.active and step.barrier_deg is not None and step.barrier_deg < 0
    np.testing.assert_allclose(step.correction_m_s2, np.linalg.norm(step.accel_ned_m_s2 - push),
                               rtol=1e-12)
    assert step.correction_m_s2 > 0.1
    assert float(np.linalg.norm(step.accel_ned_m_s2)) <= 3.0 * (1 + 1e-12)
    assert isinstance(step.correction_m_s2, float) and isinstance(step.worst, str)


def test_landmarks_outside_the_mission_are_ignored_and_order_is_the_missions() -> None:
    u = _bearings(X_EDGE)
    p = SafetyParams()
    plain = SafetyFilter(p, IDS, 3, FOV, 3.0).step_tracked(_tracked(0.0, u), np.zeros(3),
                                                          np.array([0.0, 0.0, 1.0]))
    # The tracker's rows in another order, with a landmark Z the mission does not have.
    # (Z among them, not last: the rows after it still count.)
    order = [2, 0, 3, 1]
    mixed_u = np.vstack([u[order[:2]], [[0.0, 1.0, 0.0]], u[order[2:]]])
    ids = (IDS[2], IDS[0], "Z", IDS[3], IDS[1])
    mixed = SafetyFilter(p, IDS, 3, FOV, 3.0).step_tracked(_tracked(0.0, mixed_u, ids),
                                                          np.zeros(3), np.array([0.0, 0.0, 1.0]))
    assert mixed.worst == plain.worst
    assert mixed.barrier_deg == plain.barrier_deg and mixed.margin_deg == plain.margin_deg
    # Two landmarks of four: the geometry of those two.
    two = SafetyFilter(p, IDS, 3, FOV, 3.0).step_tracked(_tracked(0.0, u[[1, 3]], ("B", "D")),
                                                        np.zeros(3), np.array([0.0, 0.0, 1.0]))
    h = _h(u[[1, 3]], "cone", p.margin_rad)
    assert two.margin_deg is not None
    np.testing.assert_allclose(two.margin_deg, math.degrees(float(h.min())), rtol=1e-9)
    assert two.worst in ("B", "D")


def test_no_command_still_advances_the_estimates() -> None:
    # No command: no filtered acceleration, but the range estimates start and follow the
    # motion: straight down at 1 m/s from 8 m above a landmark, rho predicted by hand.
    lm = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0]])
    x = np.array([0.0, 0.0, -8.0])
    w = np.array([0.0, 0.0, 1.0])
    p = SafetyParams(initial_range_m=10.0)
    sf = SafetyFilter(p, ("A", "B"), 3, FOV, 3.0)
    first = sf.step_tracked(_tracked(5.0, _bearings(x, lm), ("A", "B"), rates=False), w, None)
    assert first.accel_ned_m_s2 is None and first.barrier_deg is None and first.worst is None
    np.testing.assert_array_equal(sf.rho, [0.1, 0.1])
    np.testing.assert_array_equal(sf.last_t_s, 5.0)
    # 0.15 s later, still without rates (infinite sigma: the prediction only).
    u2 = _bearings(x + 0.15 * w, lm)
    sf.step_tracked(_tracked(5.15, u2, ("A", "B"), rates=False), w, None)
    closing = u2 @ w
    np.testing.assert_allclose(sf.rho, 0.1 + 0.01 * closing * 0.15, rtol=1e-12)
    np.testing.assert_allclose(sf.last_t_s, 5.15)


def test_lag_observers_follow_the_velocity_between_steps() -> None:
    # With the tracker's lag known the observers move (e' = w at first); without it
    # (rate_lag_s None) they stay at rest.
    u = _bearings(X_EDGE)
    w = np.array([0.0, 1.0, 0.0])
    sf = SafetyFilter(SafetyParams(), IDS, 3, FOV, 3.0)
    sf.step_tracked(_tracked(0.0, u), w, None)
    sf.step_tracked(_tracked(0.1, u), w, None)
    np.testing.assert_allclose(sf.lag_err, np.tile(0.1 * w, (4, 1)), rtol=1e-12)
    np.testing.assert_array_equal(sf.lagged, 0.0)
    blind = SafetyFilter(SafetyParams(), IDS, 3, FOV, 3.0)
    blind.step_tracked(_tracked(0.0, u, lag=False), w, None)
    blind.step_tracked(_tracked(0.1, u, lag=False), w, None)
    np.testing.assert_array_equal(blind.lag_err, 0.0)


def test_batched_filter_keeps_rows_on_take() -> None:
    # Three vehicles with their own FOV and limit; after a step, take rows 2 and 0.
    fov = np.array([FOV, math.radians(90.0), math.radians(120.0)])
    sf = SafetyFilter(SafetyParams(), IDS, 3, fov, np.array([3.0, 2.0, 4.0]), shape=(3,))
    assert sf.rho.shape == (3, 4) and sf.lag_err.shape == (3, 4, 3)
    assert np.isnan(sf.rho).all() and np.isnan(sf.last_t_s).all()
    u = np.stack([_bearings(X_EDGE + np.array([0.0, 0.0, dz])) for dz in (0.0, -1.0, -2.0)])
    mask = np.ones((3, 4), dtype=bool)
    w = np.array([[0.0, 1.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.0, 0.0]])  # row 2 still
    rates, sigma, lag = np.zeros((3, 4, 3)), np.full((3, 4), 0.01), np.full((3, 4), 0.2)
    for t in (0.0, 0.1):
        sf.step(t, u, rates, sigma, lag, mask, w, np.zeros((3, 3)), np.ones(3, dtype=bool))
    before = {n: np.copy(getattr(sf, n)) for n in ("rho", "var", "lag_err", "lagged")}
    sf.take(np.array([2, 0]))
    np.testing.assert_array_equal(sf.fov_rad, fov[[2, 0]])
    np.testing.assert_array_equal(sf.max_accel, [4.0, 3.0])
    np.testing.assert_array_equal(sf.last_t_s, [0.1, 0.1])
    for name, value in before.items():
        np.testing.assert_array_equal(getattr(sf, name), value[[2, 0]])
    # Each row's FOV is its own: the margin of row 0 (now the 120 deg camera, still, so its
    # bearings need no lag correction) is from a 60 - 2 deg cone.
    rows = [2, 0]
    out = sf.step(0.2, u[rows], rates[rows], sigma[rows], lag[rows], mask[rows], w[rows],
                  np.zeros((2, 3)), np.ones(2, dtype=bool))
    h120 = (_bearings(X_EDGE + np.array([0.0, 0.0, -2.0])) @ _unit_mean(u[2]) - math.cos(math.radians(58.0)))
    np.testing.assert_allclose(out.margin_rad[0], float(h120.min()) / math.sin(math.radians(58.0)),
                               rtol=1e-9)


def test_where_the_filter_does_not_apply() -> None:
    u = _bearings(X_EDGE)
    a_nom = np.array([[0.3, -0.2, 1.0], [0.3, -0.2, 1.0]])
    zeros = np.zeros((2, 4, 3))
    mask = np.ones((2, 4), dtype=bool)
    mask[1] = False  # row 1: nothing tracked
    out = safety_filter_batch(a_nom, np.stack([u, u]), zeros, mask, np.full((2, 4), 0.1),
                              np.zeros((2, 3)), np.array([False, True]), np.full(2, FOV),
                              np.full(2, 3.0), SafetyParams())
    np.testing.assert_array_equal(out.accel_ned_m_s2, a_nom)
    np.testing.assert_array_equal(out.applies, [False, False])
    np.testing.assert_array_equal(out.active, [False, False])
    np.testing.assert_array_equal(out.correction_m_s2, [0.0, 0.0])
    np.testing.assert_array_equal(out.barrier, [np.inf, np.inf])
    np.testing.assert_array_equal(out.margin_rad, [np.inf, np.inf])
    np.testing.assert_array_equal(out.worst, [-1, -1])
    # The gimbal's axis undefined (two opposite bearings: no mean direction).
    opposite = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    out = safety_filter_batch(a_nom[0], opposite, np.zeros((2, 3)), np.ones(2, dtype=bool),
                              np.full(2, 0.1), np.zeros(3), np.asarray(True), np.asarray(FOV),
                              np.asarray(3.0), SafetyParams())
    assert not bool(out.applies) and int(out.worst) == -1
    np.testing.assert_array_equal(out.accel_ned_m_s2, a_nom[0])


def test_no_constraint_at_all() -> None:
    # One landmark has no pair; no landmark has no cone: the command passes, nothing applies.
    a_nom = np.array([[0.5, 0.0, 0.0], [0.0, 1.0, 0.0]])
    for k, constraint in ((1, "pairwise"), (0, "cone")):
        p = SafetyParams(constraint=constraint)  # type: ignore[arg-type]
        u = np.tile([[[0.0, 0.0, 1.0]]], (2, k, 1))
        out = safety_filter_batch(a_nom, u, np.zeros((2, k, 3)), np.ones((2, k), dtype=bool),
                                  np.full((2, k), 0.1), np.zeros((2, 3)), np.ones(2, dtype=bool),
                                  np.full(2, FOV), np.full(2, 3.0), p)
        np.testing.assert_array_equal(out.accel_ned_m_s2, a_nom)
        assert out.accel_ned_m_s2.dtype == np.float64
        for flags in (out.applies, out.active, out.infeasible):
            assert flags.shape == (2,) and not flags.any()
        np.testing.assert_array_equal(out.correction_m_s2, [0.0, 0.0])
        np.testing.assert_array_equal(out.barrier, [np.inf, np.inf])
        np.testing.assert_array_equal(out.margin_rad, [np.inf, np.inf])
        np.testing.assert_array_equal(out.worst, [-1, -1])
        sf = SafetyFilter(p, ("A",) * k, 3, FOV, 3.0)
        step = sf.step_tracked(_tracked(0.0, u[0], ("A",) * k), np.zeros(3), a_nom[0])
        np.testing.assert_array_equal(step.accel_ned_m_s2, a_nom[0])
        assert step.barrier_deg is None and step.worst is None and not step.active


def test_disabled_filter_passes_the_command_and_keeps_estimating() -> None:
    u = _bearings(X_EDGE)
    push = np.array([0.0, 0.0, 3.0])
    off = SafetyFilter(replace(SafetyParams(), enabled=False), IDS, 3, FOV, 3.0)
    step = off.step_tracked(_tracked(0.0, u), np.zeros(3), push)
    np.testing.assert_array_equal(step.accel_ned_m_s2, push)
    assert not step.active and step.barrier_deg is None and step.margin_deg is None
    np.testing.assert_array_equal(off.rho, 0.1)


def _hdot(x: FloatArray, w: FloatArray, constraint: str, margin: float) -> FloatArray:
    """h' = d/ds h(x + s w), by a central difference of the geometry."""
    ds = 1e-5
    return np.asarray((_h(_bearings(x + ds * w), constraint, margin)
                       - _h(_bearings(x - ds * w), constraint, margin)) / (2 * ds), dtype=np.float64)


def test_tracker_rates_reach_the_barrier() -> None:
    # The vehicle reports no velocity, but the tracker reports the rates of a climb at 1 m/s
    # (e.g. just after one), with a tiny sigma: the filter takes the rates, so h' is the
    # climb's (every bearing narrowing: m = 0, so hb = h + tau h', whatever the ranges).
    climb = np.array([0.0, 0.0, -1.0])
    d = LANDMARKS - X_EDGE
    r = np.linalg.norm(d, axis=1)
    u = d / r[:, None]
    rates = -(climb - u * (u @ climb)[:, None]) / r[:, None]
    p = SafetyParams()
    h = _h(u, "cone", p.margin_rad)
    hd = _hdot(X_EDGE, climb, "cone", p.margin_rad)
    assert (hd > 0.01).all()
    tracked = TrackedBearings(stamp_s=0.0, landmark_ids=IDS, bearings_ned=u, rates_ned=rates,
                              rate_sigma=np.full(4, 1e-6), rate_lag_s=np.full(4, 0.2))
    step = SafetyFilter(p, IDS, 3, FOV, 3.0).step_tracked(tracked, np.zeros(3), np.zeros(3))
    assert step.barrier_deg is not None
    np.testing.assert_allclose(step.barrier_deg,
                               math.degrees(_softmin(h + p.reaction_s * hd, 1 / p.smoothing_rad)),
                               rtol=1e-6)
    # Rates without their sigma are not used (as no rates): the barrier of a still vehicle.
    half = TrackedBearings(stamp_s=0.0, landmark_ids=IDS, bearings_ned=u, rates_ned=rates)
    step = SafetyFilter(p, IDS, 3, FOV, 3.0).step_tracked(half, np.zeros(3), np.zeros(3))
    assert step.barrier_deg is not None
    np.testing.assert_allclose(step.barrier_deg, math.degrees(_softmin(h, 1 / p.smoothing_rad)),
                               rtol=1e-9)


def test_first_landmark_can_be_the_worst_and_infeasible_is_reported() -> None:
    # The mission lists B first; B is the widest bearing off the mean here, so the worst is
    # row 0 of the state and is named. Deep in the margin band at rest with a push outward,
    # the recovery gain asks for more than the limit: reported infeasible, the limit used.
    x = np.array([1.5, 0.0, -6.5])
    u = _bearings(x)
    p = SafetyParams()
    h = _h(u, "cone", p.margin_rad)
    assert int(np.argmin(h)) == 1 and h.min() < -0.05
    ids = ("B", "A", "C", "D")
    sf = SafetyFilter(p, ids, 3, FOV, 3.0)
    push = -2.0 * (u.sum(axis=0) / np.linalg.norm(u.sum(axis=0)))
    step = sf.step_tracked(_tracked(0.0, u), np.zeros(3), push)
    assert step.worst == "B"
    assert step.infeasible is True and step.active is True
    assert step.accel_ned_m_s2 is not None
    np.testing.assert_allclose(np.linalg.norm(step.accel_ned_m_s2), 3.0, rtol=1e-12)


def test_single_landmark_cone_applies() -> None:
    # One landmark: the gimbal looks straight at it (v = u), h = (1 - cos alpha) / sin alpha
    # = tan(alpha / 2) for ever; the filter applies (and lets any command through at rest).
    p = SafetyParams()
    alpha = FOV / 2 - p.margin_rad
    u = np.array([[0.0, 0.6, 0.8]])
    out = safety_filter_batch(np.array([1.0, 0.0, 0.0]), u, np.zeros((1, 3)),
                              np.array([True]), np.array([0.2]), np.zeros(3), np.asarray(True),
                              np.asarray(FOV), np.asarray(3.0), p)
    assert bool(out.applies) and not bool(out.active) and int(out.worst) == 0
    np.testing.assert_allclose(out.margin_rad, math.tan(alpha / 2), rtol=1e-12)
    np.testing.assert_array_equal(out.accel_ned_m_s2, [1.0, 0.0, 0.0])


def test_pairwise_counts_only_tracked_pairs() -> None:
    # Two of four landmarks tracked: one pair; a pair with an untracked member is no
    # constraint (its zero bearing would read as 90 deg apart). Nothing tracked: nothing applies.
    p = SafetyParams(constraint="pairwise")
    u = _bearings(X_EDGE)
    mask = np.array([[False, True, False, True], [False, False, False, False]])
    out = safety_filter_batch(np.zeros((2, 3)), np.stack([u, u]), np.zeros((2, 4, 3)), mask,
                              np.full((2, 4), 0.1), np.zeros((2, 3)), np.ones(2, dtype=bool),
                              np.full(2, FOV), np.full(2, 3.0), p)
    lim = FOV - p.margin_rad
    want = (float(u[1] @ u[3]) - math.cos(lim)) / math.sin(lim)
    np.testing.assert_allclose(out.margin_rad[0], want, rtol=1e-12)
    np.testing.assert_allclose(out.barrier[0], want, rtol=1e-12)  # one constraint, at rest
    assert int(out.worst[0]) == 4  # B-D in pair order (A-B, A-C, A-D, B-C, B-D, C-D)
    np.testing.assert_array_equal(out.applies, [True, False])
    assert int(out.worst[1]) == -1 and out.barrier[1] == np.inf


def test_flags_are_booleans_and_commands_doubles() -> None:
    # Where nothing applies the flags are boolean masks (the batched engine indexes with
    # them) and the command a float64 copy of an integer one; an integer ``apply`` counts as
    # a mask too; a disabled filter hands back the integer command as doubles.
    out = safety_filter_batch(np.array([[1, 0, 0]]), np.zeros((1, 1, 3)), np.zeros((1, 1, 3)),
                              np.ones((1, 1), dtype=bool), np.full((1, 1), 0.1), np.zeros((1, 3)),
                              np.ones(1, dtype=bool), np.full(1, FOV), np.full(1, 3.0),
                              SafetyParams(constraint="pairwise"))
    assert out.accel_ned_m_s2.dtype == np.float64
    for flags in (out.applies, out.active, out.infeasible):
        assert flags.dtype == np.bool_
    u = _bearings(X_EDGE)
    out = safety_filter_batch(np.zeros((2, 3)), np.stack([u, u]), np.zeros((2, 4, 3)),
                              np.ones((2, 4), dtype=bool), np.full((2, 4), 0.1), np.zeros((2, 3)),
                              np.array([1, 0]), np.full(2, FOV), np.full(2, 3.0), SafetyParams())
    assert out.applies.dtype == np.bool_ and out.active.dtype == np.bool_
    np.testing.assert_array_equal(out.applies, [True, False])
    off = SafetyFilter(replace(SafetyParams(), enabled=False), IDS, 3, FOV, 3.0)
    step = off.step_tracked(_tracked(0.0, u), np.zeros(3), np.array([0, 0, 2]))
    assert step.accel_ned_m_s2 is not None and step.accel_ned_m_s2.dtype == np.float64


def test_constraint_terms_say_where_the_axis_is_defined_per_row() -> None:
    # Batched (L = 2): the pairwise form has no axis and is defined on every row, shape (L,);
    # the cone's is undefined where the bearings cancel.
    u = np.stack([_bearings(X_EDGE), np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0],
                                               [0.0, -1.0, 0.0]])])
    args = (np.zeros((2, 4, 3)), np.ones((2, 4), dtype=bool), np.full((2, 4), 0.1), np.zeros((2, 3)),
            np.full(2, FOV))
    *_, valid, defined = constraint_terms(u, *args, SafetyParams(constraint="pairwise"))
    assert defined.shape == (2,) and defined.all() and valid.shape == (2, 6)
    *_, valid, defined = constraint_terms(u, *args, SafetyParams())
    np.testing.assert_array_equal(defined, [True, False])
    np.testing.assert_array_equal(valid.all(axis=1), [True, False])


def test_integer_limits_are_kept_as_doubles() -> None:
    # A mission's integer FOV or limit (``max_accel: 3``) becomes the filter's float state,
    # which the batched engine keeps and indexes: doubles, not integers.
    sf = SafetyFilter(SafetyParams(), IDS, 3, 2, 3, shape=(2,))
    assert sf.fov_rad.dtype == np.float64 and sf.max_accel.dtype == np.float64
    np.testing.assert_array_equal(sf.max_accel, [3.0, 3.0])
