"""The paper's claims about the field, and its exactness, in 2-D and 3-D.

``reference_paper_field`` is an independent, loop-based transcription of
section III (eqs. v, delta, chosenpair, flowt, flown, bump, flowadj) written
from the paper, not from the implementation; the vectorised field must match
it exactly with its keyword defaults.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.core.field import bump, eps_upper_bound, navigation_field, ramp

COINCIDENT = 1.0 - 1e-12


def unit(x: np.ndarray) -> np.ndarray:
    return x / np.linalg.norm(x)


def bearings(x: np.ndarray, landmarks: np.ndarray) -> np.ndarray:
    d = landmarks - x
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def reference_bump(x: float, eps: float) -> float:
    if x <= 0:
        return 0.0
    if x >= eps:
        return 1.0
    a2, a3 = 3.0 / eps**2, -2.0 / eps**3
    return a2 * x**2 + a3 * x**3


def reference_paper_terms(u: np.ndarray, u_star: np.ndarray, eps: float) -> dict[str, Any]:
    """Section III, term by term, with explicit loops: every term of eq. (flowadj)."""
    k, d = u.shape
    s = sum(u[i] for i in range(k))
    s_star = sum(u_star[i] for i in range(k))
    v = s / np.linalg.norm(s)
    v_star = s_star / np.linalg.norm(s_star)
    P = np.eye(d) - np.outer(v, v) / (v @ v)
    f_t = -P @ v_star
    best, delta_hat = None, math.inf
    deltas = []
    for i in range(k):
        for j in range(i + 1, k):
            if u_star[i] @ u_star[j] >= COINCIDENT:
                continue
            delta = u[i] @ u[j] - u_star[i] @ u_star[j]
            deltas.append(delta)
            if delta < delta_hat:
                best, delta_hat = (i, j), delta
    assert best is not None
    f_n = np.sign(delta_hat) * v
    nt, nn = np.linalg.norm(f_t), np.linalg.norm(f_n)
    ft0 = f_t / nt if nt > 0 else np.zeros(d)
    fn0 = f_n / nn if nn > 0 else np.zeros(d)
    g_t = min(1.0, math.sqrt(1.0 - v @ v_star))
    g_n = max(0.0, v @ v_star) * reference_bump(delta_hat, eps) + reference_bump(-delta_hat, eps)
    widest = max(math.acos(max(-1.0, min(1.0, float(u[i] @ u[j]))))
                 for i in range(k) for j in range(i + 1, k))
    return {"v": v, "v_star": v_star, "deltas": np.array(deltas), "pair": best,
            "delta_min": delta_hat, "delta_range": delta_hat, "f_t": f_t, "f_n": f_n,
            "g_t": g_t, "g_n": g_n, "s": float(fn0 @ v) * g_n,
            "delta_abs_max": max(abs(x) for x in deltas), "max_pair_angle_rad": widest,
            "f": g_t * ft0 + g_n * fn0}


def reference_paper_field(u: np.ndarray, u_star: np.ndarray, eps: float) -> np.ndarray:
    """f of section III (the sum of the terms above)."""
    f: np.ndarray = reference_paper_terms(u, u_star, eps)["f"]
    return f


def reference_general_terms(u: np.ndarray, u_star: np.ndarray, eps: float, terminal: str,
                            proxy: str, margin: float) -> dict[str, Any]:
    """CONTRACT section 7's general form, written from the contract's text (loops, no numpy
    tricks): the paper's terms for v, v*, f_t, the deltas and the pair, then s by branch."""
    ref = reference_paper_terms(u, u_star, eps)
    h = reference_bump if terminal == "paper" else (lambda x, e: min(1.0, max(0.0, x / e)))
    deltas = ref["deltas"]
    delta_min = ref["delta_min"]
    delta_range = delta_min if proxy == "min" else sum(deltas) / len(deltas)
    c = float(ref["v"] @ ref["v_star"])
    if delta_min >= -margin:
        s = max(0.0, c) * float(np.sign(delta_range)) * h(abs(delta_range), eps)
    else:
        s = -h(-(delta_min + margin), eps)
    nt = np.linalg.norm(ref["f_t"])
    ft0 = ref["f_t"] / nt if nt > 0 else np.zeros(u.shape[1])
    return {**ref, "delta_range": delta_range, "s": s, "g_n": abs(s),
            "f": ref["g_t"] * ft0 + s * ref["v"]}


TERMS = ("v", "v_star", "deltas", "delta_min", "delta_range", "f_t", "f_n", "g_t", "g_n", "s",
         "delta_abs_max", "max_pair_angle_rad", "f")


def assert_terms_equal(got: Any, want: dict[str, Any]) -> None:
    assert got.pair == want["pair"]
    for name in TERMS:
        np.testing.assert_allclose(getattr(got, name), want[name], rtol=0, atol=1e-12,
                                   err_msg=name)


@st.composite
def scenes(draw: st.DrawFn, dims: tuple[int, ...] = (2, 3)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(landmarks (k, d), home x*, position x) with everything at least 0.5 m apart."""
    d = draw(st.sampled_from(dims))
    k = draw(st.integers(2, 8))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    for _ in range(100):
        lms = rng.uniform(-10, 10, size=(k, d))
        home = rng.uniform(-10, 10, size=d)
        x = rng.uniform(-15, 15, size=d)
        pts = np.vstack([lms, home, x])
        gaps = np.linalg.norm(pts[:, None] - pts[None], axis=2) + np.eye(k + 2) * 99
        if gaps.min() > 0.5:
            return lms, home, x
    raise AssertionError("no scene")


EPS = 0.05


@given(scenes())
@settings(max_examples=300, deadline=None)
def test_field_defaults_equal_the_paper_reference(scene: tuple[np.ndarray, ...]) -> None:
    lms, home, x = scene
    u, u_star = bearings(x, lms), bearings(home, lms)
    if np.linalg.norm(u.sum(0)) < 1e-6 or np.linalg.norm(u_star.sum(0)) < 1e-6:
        return
    got = navigation_field(u, u_star, EPS)
    want = reference_paper_field(u, u_star, EPS)
    np.testing.assert_allclose(got.f, want, atol=1e-12)


@given(scenes())
@settings(max_examples=300, deadline=None)
def test_field_terms_equal_the_paper_reference_term_by_term(scene: tuple[np.ndarray, ...]) -> None:
    """v, v*, the deltas, the pair, f_t, f_n, g_t, g_n, s: each, not only their sum f."""
    lms, home, x = scene
    u, u_star = bearings(x, lms), bearings(home, lms)
    if np.linalg.norm(u.sum(0)) < 1e-6 or np.linalg.norm(u_star.sum(0)) < 1e-6:
        return
    assert_terms_equal(navigation_field(u, u_star, EPS), reference_paper_terms(u, u_star, EPS))


@given(scenes(), st.sampled_from(["paper", "linear"]), st.sampled_from(["min", "mean"]),
       st.sampled_from([0.0, 0.01, 0.2]), st.sampled_from([0.05, 0.3]))
@settings(max_examples=300, deadline=None)
def test_field_general_form_equals_the_contract_term_by_term(
    scene: tuple[np.ndarray, ...], terminal: str, proxy: str, margin: float, eps: float
) -> None:
    lms, home, x = scene
    u, u_star = bearings(x, lms), bearings(home, lms)
    if np.linalg.norm(u.sum(0)) < 1e-6 or np.linalg.norm(u_star.sum(0)) < 1e-6:
        return
    got = navigation_field(u, u_star, eps, terminal, proxy, margin)  # type: ignore[arg-type]
    assert_terms_equal(got, reference_general_terms(u, u_star, eps, terminal, proxy, margin))


@given(scenes())
@settings(max_examples=300, deadline=None)
def test_field_tangential_is_orthogonal_to_normal(scene: tuple[np.ndarray, ...]) -> None:
    """Lemma (ortho): f_t . f_n = 0."""
    lms, home, x = scene
    fv = navigation_field(bearings(x, lms), bearings(home, lms), EPS)
    assert abs(float(fv.f_t @ fv.f_n)) < 1e-12


@given(scenes())
@settings(max_examples=300, deadline=None)
def test_field_tangential_is_tangent_to_the_k_ellipsoid(scene: tuple[np.ndarray, ...]) -> None:
    """grad(theta) . f_t = 0 with theta(x) = sum |x - p_i| (gradient by finite differences)."""
    lms, home, x = scene
    fv = navigation_field(bearings(x, lms), bearings(home, lms), EPS)

    def theta(y: np.ndarray) -> float:
        return float(np.linalg.norm(y - lms, axis=1).sum())

    h = 1e-6
    grad = np.array([(theta(x + h * e) - theta(x - h * e)) / (2 * h) for e in np.eye(x.size)])
    scale = np.linalg.norm(grad) * np.linalg.norm(fv.f_t) + 1e-12
    assert abs(float(grad @ fv.f_t)) / scale < 1e-5


@given(scenes(), st.sampled_from(["paper", "linear"]), st.sampled_from(["min", "mean"]),
       st.sampled_from([0.0, 0.01]))
@settings(max_examples=200, deadline=None)
def test_field_is_zero_at_home(scene: tuple[np.ndarray, ...], terminal: str, proxy: str,
                               margin: float) -> None:
    lms, home, _ = scene
    u_star = bearings(home, lms)
    fv = navigation_field(u_star, u_star, EPS, terminal, proxy, margin)  # type: ignore[arg-type]
    np.testing.assert_allclose(fv.f, 0.0, atol=1e-7)
    assert fv.delta_min == pytest.approx(0.0, abs=1e-12)


@given(scenes())
@settings(max_examples=300, deadline=None)
def test_field_step_along_v_lowers_sum_of_pairwise_cosines(scene: tuple[np.ndarray, ...]) -> None:
    """Theorem (away): moving along v decreases sum_{i<j} u_i . u_j."""
    lms, home, x = scene
    u = bearings(x, lms)
    if np.linalg.norm(u.sum(0)) < 1e-3:
        return
    fv = navigation_field(u, bearings(home, lms), EPS)

    def cos_sum(y: np.ndarray) -> float:
        b = bearings(y, lms)
        g = b @ b.T
        return float(g[np.triu_indices(len(lms), 1)].sum())

    h = 1e-4
    assert cos_sum(x + h * fv.v) < cos_sum(x)


@given(scenes(), st.booleans())
@settings(max_examples=200, deadline=None)
def test_field_tangential_vanishes_where_v_is_plus_or_minus_v_star(
    scene: tuple[np.ndarray, ...], opposite: bool
) -> None:
    lms, home, _ = scene
    u_star = bearings(home, lms)
    if np.linalg.norm(u_star.sum(0)) < 1e-3:
        return
    u = -u_star if opposite else u_star
    fv = navigation_field(u, u_star, EPS)
    np.testing.assert_allclose(fv.f_t, 0.0, atol=1e-12)


@pytest.mark.parametrize("d", [2, 3])
def test_field_is_finite_at_the_geometric_median(d: int) -> None:
    e = np.eye(d)[0]
    lms = np.vstack([e, -e, np.eye(d)[1] * 3])
    u_star = bearings(np.eye(d)[1] * 10, lms)
    # At the midpoint of the two opposite landmarks with the third far off: u sums to near
    # zero only with symmetric pairs; use exactly opposite bearings for the median case.
    u = np.vstack([e, -e])
    fv = navigation_field(u, u_star[:2], EPS)
    assert np.all(np.isfinite(fv.f)) and not fv.v.any()
    np.testing.assert_array_equal(fv.f, 0.0)


@pytest.mark.parametrize("d", [2, 3])
def test_field_is_finite_on_a_landmarks_line_and_for_collinear_landmarks(d: int) -> None:
    e = np.eye(d)[0]
    lms = np.vstack([e * 2, e * 5, e * 9])  # collinear landmarks
    home = np.eye(d)[1] * 4
    x_on_line = -e * 3  # on their common line: all bearings equal
    for x in (x_on_line, np.eye(d)[1] * -2 + e):
        for opts in (("paper", "min", 0.0), ("linear", "mean", 0.01)):
            fv = navigation_field(bearings(x, lms), bearings(home, lms), EPS, *opts)  # type: ignore[arg-type]
            assert np.all(np.isfinite(fv.f))
            assert np.all(np.isfinite(fv.f_t)) and np.all(np.isfinite(fv.f_n))


def test_field_chosen_pair_skips_coincident_desired_bearings() -> None:
    u_star = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    u = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    fv = navigation_field(u, u_star, EPS)
    # Pair (0, 1) has the lowest delta (-1) but equal desired bearings: excluded.
    assert fv.pair != (0, 1)
    assert fv.delta_min == pytest.approx(0.0)


def test_field_mean_proxy_is_the_mean_over_valid_pairs() -> None:
    rng = np.random.default_rng(3)
    lms = rng.uniform(-5, 5, (5, 3))
    u, u_star = bearings(np.array([9.0, 1, 2]), lms), bearings(np.zeros(3), lms)
    fv = navigation_field(u, u_star, EPS, range_proxy="mean")
    i, j = np.triu_indices(5, 1)
    deltas = np.sum(u[i] * u[j], 1) - np.sum(u_star[i] * u_star[j], 1)
    assert fv.delta_range == pytest.approx(deltas.mean())
    # CONTRACT 7: the mean is (|sum u|^2 - |sum u*|^2) / (k (k - 1)).
    closed = (np.sum(u.sum(0) ** 2) - np.sum(u_star.sum(0) ** 2)) / (5 * 4)
    assert fv.delta_range == pytest.approx(closed)
    assert fv.delta_min == pytest.approx(deltas.min())


def test_field_general_form_branches() -> None:
    """s follows CONTRACT 7 in each branch: pull, repel past the margin, dead band."""
    u_star = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    eps = 0.2
    # Too far (angle 60 < 90 desired): delta = 0.5 > 0, v = v*: pull with h(0.5) = 1.
    far = np.array([[math.cos(0.26), math.sin(0.26), 0.0], [math.sin(0.26), math.cos(0.26), 0.0]])
    fv = navigation_field(far, u_star, eps, "linear", "min", 0.0)
    assert fv.s == pytest.approx(1.0) and fv.g_n == pytest.approx(1.0)
    # Slightly too close: delta_min = -0.005, within margin 0.01: pull branch with mean sign.
    a = math.acos(-0.005) / 2
    close = np.array([[math.cos(math.pi / 4 - a), math.sin(math.pi / 4 - a), 0],
                      [math.sin(math.pi / 4 - a), math.cos(math.pi / 4 - a), 0]])
    fv = navigation_field(close, u_star, eps, "linear", "min", 0.01)
    assert fv.delta_min == pytest.approx(-0.005)
    assert fv.s == pytest.approx(-0.005 / eps)
    # Past the margin: repel with h(-(delta + m)).
    fv = navigation_field(close, u_star, eps, "linear", "min", 0.001)
    assert fv.s == pytest.approx(-(0.005 - 0.001) / eps)


def test_bump_and_ramp_values() -> None:
    assert bump(-1, 0.1) == 0 and bump(0.2, 0.1) == 1
    assert bump(0.05, 0.1) == pytest.approx(0.5)
    assert bump(0.01, 0.1) == pytest.approx(3 * 0.01 - 2 * 0.001)
    assert ramp(0.05, 0.1) == pytest.approx(0.5) and ramp(-0.1, 0.1) == 0 and ramp(1, 0.1) == 1


def test_eps_upper_bound_is_min_cos_minus_cos_fov() -> None:
    u_star = np.array([[1.0, 0.0], [0.0, 1.0], [math.sqrt(0.5), math.sqrt(0.5)]])
    assert eps_upper_bound(u_star, math.radians(120)) == pytest.approx(0.0 + 0.5)


def test_field_rejects_bad_options_and_shapes() -> None:
    u = np.eye(3)[:2]
    with pytest.raises(ValueError, match="terminal"):
        navigation_field(u, u, 0.1, terminal="cubic")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="range_proxy"):
        navigation_field(u, u, 0.1, range_proxy="median")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="eps"):
        navigation_field(u, u, 0.0)
    with pytest.raises(ValueError, match="shape"):
        navigation_field(u, np.eye(3), 0.1)
    with pytest.raises(ValueError, match="finite"):
        navigation_field(np.array([[np.nan, 0, 0], [0, 1.0, 0]]), u, 0.1)


@given(scenes(), st.sampled_from(["paper", "linear"]), st.sampled_from(["min", "mean"]))
@settings(max_examples=200, deadline=None)
def test_field_is_finite_and_bounded_everywhere(scene: tuple[np.ndarray, ...], terminal: str,
                                                proxy: str) -> None:
    lms, home, x = scene
    fv = navigation_field(bearings(x, lms), bearings(home, lms), EPS, terminal, proxy, 0.01)  # type: ignore[arg-type]
    values = [*fv.f, *fv.f_t, *fv.f_n, fv.s, fv.g_t, fv.g_n, fv.delta_min, fv.delta_range]
    assert all(math.isfinite(float(c)) for c in values)
    assert np.linalg.norm(fv.f) <= math.sqrt(2) + 1e-12


# Edges of the input and of the branches (each found by a mutant that survived the tests above;
# tests/mutation/equivalent.md lists the ones no test can tell apart).


def test_field_terms_with_coincident_desired_bearings_skip_that_pair() -> None:
    """Landmark 1 behind landmark 0 as seen from home: pair (0, 1) has equal u*, left out of
    the deltas and the pair (eq. (chosenpair)); every term as the transcription says."""
    rng = np.random.default_rng(5)
    home = np.zeros(3)
    lms = rng.uniform(-5, 5, (3, 3))
    lms = np.vstack([lms[:1], home + 2.0 * (lms[0] - home), lms[1:]])
    pairs = set()
    for x in rng.uniform(-9, 9, (60, 3)):
        u, u_star = bearings(x, lms), bearings(home, lms)
        want = reference_paper_terms(u, u_star, EPS)
        assert len(want["deltas"]) == 5
        assert_terms_equal(navigation_field(u, u_star, EPS), want)
        pairs.add(want["pair"])
    # The argmin lands on (2, 3) too, where row indices not filtered like the deltas would
    # name (1, 3): the mask must apply to both.
    assert {(1, 3), (2, 3)} <= pairs


def test_field_with_every_desired_bearing_equal_has_no_pair_and_no_normal_term() -> None:
    u_star = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    u = np.array([[0.6, 0.0, 0.8], [0.0, 0.6, 0.8]])
    fv = navigation_field(u, u_star, EPS, "linear", "mean", 0.01)
    assert fv.pair == (-1, -1)
    assert (fv.delta_min, fv.delta_range, fv.delta_abs_max, fv.s, fv.g_n) == (0.0, 0.0, 0.0, 0.0, 0.0)
    assert fv.deltas.size == 0
    np.testing.assert_array_equal(fv.f_n, 0.0)
    np.testing.assert_allclose(fv.f, fv.g_t * fv.f_t / np.linalg.norm(fv.f_t), atol=1e-15)


@pytest.mark.parametrize("d", [2, 3])
def test_field_of_one_landmark_is_defined_and_has_no_pair(d: int) -> None:
    u = np.eye(d)[:1]
    u_star = np.eye(d)[1:2]
    fv = navigation_field(u, u_star, EPS)
    assert fv.pair == (-1, -1) and fv.max_pair_angle_rad == 0.0
    assert np.all(np.isfinite(fv.f))


def test_field_at_home_has_no_normal_direction() -> None:
    """sign(0) = 0 in eq. (flown): at home f_n is zero, not v."""
    rng = np.random.default_rng(2)
    lms = rng.uniform(-5, 5, (4, 3))
    u_star = bearings(np.array([0.0, 0.0, 9.0]), lms)
    fv = navigation_field(u_star, u_star, EPS)
    assert fv.delta_min == 0.0
    np.testing.assert_array_equal(fv.f_n, 0.0)


def test_field_opposite_bearings_whose_cosine_rounds_below_minus_one() -> None:
    a = np.array([0.36486176735685877, 0.9240647543268905, -0.11393077078653184])
    u = np.vstack([a, -a])
    assert float(u[0] @ u[1]) < -1.0  # rounding: acos of it would raise
    fv = navigation_field(u, np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), EPS)
    assert fv.max_pair_angle_rad == math.pi


def test_field_guard_starts_strictly_below_minus_the_margin() -> None:
    """delta_min == -m exactly (here 0, one pair at its home angle, the others narrower) is
    still the pull branch: s follows the mean, it is not the guard's -h(0) = 0."""
    u_star = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    u = u_star.copy()
    u[2] = unit(np.array([0.3, 0.3, 1.0]))
    fv = navigation_field(u, u_star, 0.5, "linear", "mean", 0.0)
    assert fv.delta_min == 0.0 and fv.pair == (0, 1) and fv.delta_range > 0.0
    assert fv.s > 0.0


def test_field_pull_at_a_delta_of_exactly_one() -> None:
    """Desired bearings 90 deg apart, both now the same: delta = 1, a full pull along v."""
    u_star = np.array([[1.0, 0.0], [0.0, 1.0]])
    u = np.array([[1.0, 0.0], [1.0, 0.0]])
    for proxy in ("min", "mean"):
        fv = navigation_field(u, u_star, EPS, "linear", proxy)  # type: ignore[arg-type]
        assert fv.delta_range == 1.0
        assert fv.s == pytest.approx(math.sqrt(0.5))


def test_field_computes_in_double_precision_whatever_the_input_dtype() -> None:
    rng = np.random.default_rng(4)
    lms = rng.uniform(-5, 5, (4, 3))
    u32 = bearings(np.array([3.0, 4.0, 8.0]), lms).astype(np.float32)
    s32 = bearings(np.zeros(3), lms).astype(np.float32)
    got = navigation_field(u32, s32, EPS)
    want = navigation_field(u32.astype(np.float64), s32.astype(np.float64), EPS)
    for name in TERMS:
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    assert eps_upper_bound(s32, 1.5) == eps_upper_bound(s32.astype(np.float64), 1.5)


def test_field_cached_home_terms_are_read_only() -> None:
    """v* is shared with the cache of home terms: a caller writing to it must fail, not
    change the next evaluation's v*. (Home bearings of their own, so that the cache entry is
    made by this test and not by an earlier one.)"""
    u = unit(np.array([0.123, 0.456, 0.789])), unit(np.array([-0.321, 0.654, 0.987]))
    fv = navigation_field(np.array(u), np.array(u), EPS)
    with pytest.raises(ValueError, match="read-only"):
        fv.v_star[0] = 5.0


def test_field_equal_bearings_whose_cosine_rounds_above_one() -> None:
    a = np.array([0.36486176735685877, 0.9240647543268905, -0.11393077078653184])
    u = np.vstack([a, a])
    assert float(u[0] @ u[1]) > 1.0  # rounding: acos of it would raise
    fv = navigation_field(u, np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), EPS)
    assert fv.max_pair_angle_rad == 0.0


def test_field_tangential_gain_must_be_positive() -> None:
    u = np.eye(3)[:2]
    with pytest.raises(ValueError, match=r"^tangential_gain must be positive, got 0.0$"):
        navigation_field(u, u, 0.1, tangential_gain=0.0)


def test_eps_upper_bound_takes_the_minimum_over_every_pair() -> None:
    """Four bearings in 3-D (k != d); the smallest cosine is that of pair (1, 3), -0.36."""
    u_star = np.array([[1.0, 0.0, 0.0], [0.8, 0.6, 0.0], [0.0, 0.6, 0.8], [0.0, -0.6, 0.8]])
    assert eps_upper_bound(u_star, math.radians(90)) == pytest.approx(-0.36, abs=1e-12)


@pytest.mark.parametrize(("u", "what"), [
    (np.zeros((0, 3)), "k = 0"),
    (np.ones((2, 4)) / 2.0, "d = 4"),
    (np.ones((2, 1)), "d = 1"),
])
def test_field_rejects_shapes_outside_k_ge_1_and_d_in_2_3(u: np.ndarray, what: str) -> None:
    with pytest.raises(ValueError, match="shape"):
        navigation_field(u, u, EPS)


def test_field_error_messages_name_the_input() -> None:
    u = np.eye(3)[:2]
    with pytest.raises(ValueError, match=r"^guard_margin must be >= 0, got -0.1$"):
        navigation_field(u, u, 0.1, guard_margin=-0.1)
    with pytest.raises(ValueError, match=r"^bearings must be finite$"):
        navigation_field(np.array([[np.inf, 0, 0], [0, 1.0, 0]]), u, 0.1)
