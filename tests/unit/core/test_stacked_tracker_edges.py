"""companion/core/stacked_tracker.py's outputs on a state set by hand (found by a mutation run,
docs/testing.md): the bearing rate, its sigma and the lag of :func:`stacked_rates`, and the
rows of :func:`stacked_estimate` a track not usable leaves at 0, over a batch of episodes
(leading shape (N, n), as the batched engine passes), and the module's functions over such a
batch with one hold per episode against filterpy's tracker run on each episode alone (the
batched lockstep engine's path; its own tests are too slow for mutmut). The engine comparison
(test_stacked_tracker.py) compares bearings only; these are the other three outputs.

Expected values by hand: the rate is d/dt of u_p / |u_p| for u_p = u + dt w, and a block's
mean over the tangent plane is the mean of t^T M t over two orthonormal tangent vectors t
written out (not the trace formula the code uses)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.stacked_tracker import (
    StackedTracks,
    stacked_apply,
    stacked_estimate,
    stacked_expire,
    stacked_rates,
    stacked_usable,
    symmetric_inverse,
)
from companion.core.tracker import CHI2_999, BearingTracker
from companion.core.types import BearingFrame, Detection

# One track, at stamp 1.0 s, asked at 1.5 s (dt = 0.5): u_p = u + w / 2 = (1, 0.75, 0),
# |u_p| = 1.25, u_hat = (0.8, 0.6, 0); tangent vectors t1 = (-0.6, 0.8, 0), t2 = (0, 0, 1).
U = np.array([0.6, 0.0, 0.0])
W = np.array([0.8, 1.5, 0.0])
DT = 0.5
T1 = np.array([-0.6, 0.8, 0.0])
T2 = np.array([0.0, 0.0, 1.0])
A = np.diag([0.03, 0.05, 0.02])
B = np.diag([0.02, 0.01, 0.01])
C = np.diag([0.01, 0.02, 0.03])
PSD = 0.02
# w . u_hat = 0.64 + 0.9 = 1.54; P(u_hat) w = w - 1.54 u_hat = (-0.432, 0.576, 0); over 1.25:
RATE = np.array([-0.3456, 0.4608, 0.0])


def _tangent_mean(m: np.ndarray) -> float:
    return float(T1 @ m @ T1 + T2 @ m @ T2) / 2.0


def _tracks() -> tuple[StackedTracks, np.ndarray]:
    """Two episodes of two landmarks: (the hand track, a row never started) and (the hand
    track with B = 0, i.e. a new track that knows no rate, the hand track)."""
    tracks = StackedTracks.empty((2, 2), 3)
    for e, i in ((0, 0), (1, 0), (1, 1)):
        tracks.u[e, i], tracks.w[e, i] = U, W
        tracks.a[e, i], tracks.b[e, i], tracks.c[e, i] = A, B, C
        tracks.stamp[e, i] = 1.0
    tracks.b[1, 0] = 0.0
    usable = np.array([[True, False], [True, True]])
    return tracks, usable


def test_hand_tangent_means() -> None:
    # The hand values the tests below use (t1 and t2 orthonormal, orthogonal to u_hat).
    assert math.isclose(_tangent_mean(C), (0.0036 + 0.0128 + 0.03) / 2.0)
    np.testing.assert_allclose([T1 @ T1, T2 @ T2, T1 @ T2, T1 @ [0.8, 0.6, 0.0]], [1, 1, 0, 0],
                               atol=1e-15)


def test_stacked_rates_on_a_hand_state_over_a_batch() -> None:
    tracks, usable = _tracks()

    rates, sigma, lag = stacked_rates(tracks, 1.5, usable, PSD)

    np.testing.assert_allclose(rates[0, 0], RATE, atol=1e-12)
    np.testing.assert_allclose(rates[1, 0], RATE, atol=1e-12)
    np.testing.assert_allclose(rates[1, 1], RATE, atol=1e-12)
    # sigma: sqrt(C's tangent mean + rate_psd dt).
    want_sigma = math.sqrt(_tangent_mean(C) + PSD * DT)
    np.testing.assert_allclose(sigma[0, 0], want_sigma, rtol=1e-12)
    np.testing.assert_allclose(sigma[1, 1], want_sigma, rtol=1e-12)
    # lag: A's tangent mean over B's; infinite while B is 0.
    np.testing.assert_allclose(lag[0, 0], _tangent_mean(A) / _tangent_mean(B), rtol=1e-12)
    np.testing.assert_allclose(lag[1, 1], _tangent_mean(A) / _tangent_mean(B), rtol=1e-12)
    assert lag[1, 0] == math.inf
    # The row not usable is 0 in all three.
    assert rates.dtype == sigma.dtype == lag.dtype == np.float64
    np.testing.assert_array_equal(rates[0, 1], [0.0, 0.0, 0.0])
    assert sigma[0, 1] == 0.0 and lag[0, 1] == 0.0


def test_stacked_rates_is_the_time_derivative_of_the_estimate() -> None:
    # The same rate as a central difference of u_p(t) / |u_p(t)|, written out by hand.
    tracks, usable = _tracks()
    h = 1e-6

    def u_hat(t: float) -> np.ndarray:
        up = U + (t - 1.0) * W
        out: np.ndarray = up / math.sqrt(float(up @ up))
        return out

    numeric = (u_hat(1.5 + h) - u_hat(1.5 - h)) / (2 * h)
    rates, _, _ = stacked_rates(tracks, 1.5, usable, PSD)
    np.testing.assert_allclose(rates[0, 0], numeric, atol=1e-8)


def test_stacked_rates_in_the_plane() -> None:
    # d = 2: u_p = (1, 0.75) as above, the tangent is t = (-0.6, 0.8) alone, and a block's
    # tangent mean is t^T M t.
    tracks = StackedTracks.empty((1,), 2)
    tracks.u[0], tracks.w[0] = U[:2], W[:2]
    tracks.a[0], tracks.b[0], tracks.c[0] = A[:2, :2], B[:2, :2], C[:2, :2]
    tracks.stamp[0] = 1.0
    t = T1[:2]

    rates, sigma, lag = stacked_rates(tracks, 1.5, np.array([True]), PSD)

    np.testing.assert_allclose(rates[0], RATE[:2], atol=1e-12)
    np.testing.assert_allclose(sigma[0], math.sqrt(float(t @ C[:2, :2] @ t) + PSD * DT), rtol=1e-12)
    np.testing.assert_allclose(lag[0], float(t @ A[:2, :2] @ t) / float(t @ B[:2, :2] @ t),
                               rtol=1e-12)


def test_stacked_estimate_leaves_rows_not_usable_at_zero() -> None:
    tracks, usable = _tracks()

    got = stacked_estimate(tracks, 1.5, usable)

    np.testing.assert_allclose(got[0, 0], [0.8, 0.6, 0.0], atol=1e-15)
    np.testing.assert_array_equal(got[0, 1], [0.0, 0.0, 0.0])


def test_take_keeps_the_episodes_asked_for() -> None:
    # The batched engine's StackedTracks.take: every field indexed along the episode axis.
    tracks, _ = _tracks()
    tracks.hits[1] = [4, 5]
    tracks.confirmed[1, 1] = True

    got = tracks.take(np.array([1]))

    assert got.u.shape == (1, 2, 3) and got.a.shape == (1, 2, 3, 3)
    np.testing.assert_array_equal(got.b[0, 0], np.zeros((3, 3)))  # episode 1's B = 0 track
    np.testing.assert_array_equal(got.b[0, 1], B)
    np.testing.assert_array_equal(got.hits[0], [4, 5])
    np.testing.assert_array_equal(got.confirmed[0], [False, True])
    np.testing.assert_array_equal(got.stamp[0], [1.0, 1.0])
    np.testing.assert_array_equal(got.last_seen[0], [-math.inf, -math.inf])


def _bearing(d: int, angle_rad: float) -> np.ndarray:
    v = np.array([math.cos(angle_rad), math.sin(angle_rad), 0.3])[:d]
    out: np.ndarray = v / np.linalg.norm(v)
    return out


@pytest.mark.parametrize(("d", "n"), [(3, 2), (2, 3)])
def test_a_batch_of_episodes_is_each_episode_run_alone(d: int, n: int) -> None:
    # Two episodes (holds 0.3 s and 0.1 s), n landmarks turning at their own rates. Landmark
    # 1 is missed for 0.23 s (held by episode 0, dropped and restarted by episode 1),
    # landmark 0 is last seen 2 frames before the end (usable at the later control times
    # in episode 0 only), and episode 0's landmark 0 has a 20 deg outlier the gate rejects.
    holds = np.array([0.3, 0.1])
    psd, rate_std, confirm, sigma = 0.005, 0.5, 2, math.radians(0.5)
    ids = [f"L{i}" for i in range(n)]
    refs = [BearingTracker(ids, noise_deg=0.5, hold_s=float(h), confirm_frames=confirm,
                           rate_psd=psd, init_rate_std=rate_std) for h in holds]
    tracks = StackedTracks.empty((2, n), d)
    gated = np.zeros(2, dtype=np.int64)
    t = 0.0
    for k in range(15):
        t = k / 30
        z = np.array([[_bearing(d, 0.3 * i + 0.2 * e + (0.2 + 0.1 * i - 0.15 * e) * t)
                       for i in range(n)] for e in range(2)])
        seen = np.ones((2, n), dtype=bool)
        seen[:, 1] = not 5 <= k <= 10
        seen[:, 0] = k <= 12
        if k == 8:
            z[0, 0] = _bearing(d, 0.3 * 0 + 0.2 * 0 + 0.2 * t + math.radians(20.0))
        stacked_expire(tracks, t, holds)
        used, rejected = stacked_apply(tracks, z, seen, np.full((2, n), sigma), t, psd,
                                       rate_std, confirm, CHI2_999[d])
        gated += rejected
        for e, ref in enumerate(refs):
            ref.update(BearingFrame(t, tuple(Detection(ids[i], z[e, i])
                                             for i in range(n) if seen[e, i])))
            assert used[e] == ref.last_accepted
    assert [int(g) for g in gated] == [ref.gated_out for ref in refs] == [1, 0]
    for t_ctl in (t, t + 0.05, t + 0.12):
        usable = stacked_usable(tracks, t_ctl, holds)
        u = stacked_estimate(tracks, t_ctl, usable)
        rates, sig, lag = stacked_rates(tracks, t_ctl, usable, psd)
        for e, ref in enumerate(refs):
            want = ref.estimate(t_ctl)
            rows = [ids.index(lid) for lid in want.landmark_ids]
            assert list(np.flatnonzero(usable[e])) == rows
            assert want.rates_ned is not None and want.rate_sigma is not None
            assert want.rate_lag_s is not None
            np.testing.assert_allclose(u[e, rows], want.bearings_ned, rtol=0, atol=1e-9)
            np.testing.assert_allclose(rates[e, rows], want.rates_ned, rtol=1e-7, atol=1e-9)
            np.testing.assert_allclose(sig[e, rows], want.rate_sigma, rtol=1e-7)
            np.testing.assert_allclose(lag[e, rows], want.rate_lag_s, rtol=1e-7)
    # The holds did act: episode 0 still uses landmark 0 at the last control time, episode 1
    # does not.
    assert stacked_usable(tracks, t + 0.12, holds)[:, 0].tolist() == [True, False]


@pytest.mark.parametrize("d", [2, 3])
def test_symmetric_inverse_over_a_batch(d: int) -> None:
    # Leading shape (2, 3): each block times its inverse is the identity.
    rng = np.random.default_rng(5)
    m = rng.normal(size=(2, 3, d, d))
    s = m @ np.swapaxes(m, -1, -2) + 0.5 * np.eye(d)
    got = symmetric_inverse(s)
    assert got.shape == s.shape
    np.testing.assert_allclose(s @ got, np.broadcast_to(np.eye(d), s.shape), atol=1e-10)
