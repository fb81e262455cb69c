"""companion/core/stacked_tracker.py's outputs on a state set by hand (found by a mutation run,
docs/testing.md): the bearing rate, its sigma and the lag of :func:`stacked_rates`, and the
rows of :func:`stacked_estimate` a track not usable leaves at 0, over a batch of episodes
(leading shape (N, n), as the batched engine passes). The engine comparison
(test_stacked_tracker.py) compares bearings only; these are the other three outputs.

Expected values by hand: the rate is d/dt of u_p / |u_p| for u_p = u + dt w, and a block's
mean over the tangent plane is the mean of t^T M t over two orthonormal tangent vectors t
written out (not the trace formula the code uses)."""

from __future__ import annotations

import math

import numpy as np

from companion.core.stacked_tracker import StackedTracks, stacked_estimate, stacked_rates

# One track, at stamp 0.5 s, asked at 1.5 s (dt = 1): u_p = u + w = (1, 0.75, 0), |u_p| = 1.25,
# u_hat = (0.8, 0.6, 0); tangent vectors t1 = (-0.6, 0.8, 0), t2 = (0, 0, 1).
U = np.array([0.6, 0.0, 0.0])
W = np.array([0.4, 0.75, 0.0])
T1 = np.array([-0.6, 0.8, 0.0])
T2 = np.array([0.0, 0.0, 1.0])
A = np.diag([0.03, 0.05, 0.02])
B = np.diag([0.02, 0.01, 0.01])
C = np.diag([0.01, 0.02, 0.03])
PSD = 0.02
# w . u_hat = 0.32 + 0.45 = 0.77; P(u_hat) w = w - 0.77 u_hat = (-0.216, 0.288, 0); over 1.25:
RATE = np.array([-0.1728, 0.2304, 0.0])


def _tangent_mean(m: np.ndarray) -> float:
    return float(T1 @ m @ T1 + T2 @ m @ T2) / 2.0


def _tracks() -> tuple[StackedTracks, np.ndarray]:
    """Two episodes of two landmarks: (the hand track, a row never started) and (the hand
    track with B = 0, i.e. a new track that knows no rate, the hand track)."""
    tracks = StackedTracks.empty((2, 2), 3)
    for e, i in ((0, 0), (1, 0), (1, 1)):
        tracks.u[e, i], tracks.w[e, i] = U, W
        tracks.a[e, i], tracks.b[e, i], tracks.c[e, i] = A, B, C
        tracks.stamp[e, i] = 0.5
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
    want_sigma = math.sqrt(_tangent_mean(C) + PSD * 1.0)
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
        up = U + (t - 0.5) * W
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
    tracks.stamp[0] = 0.5
    t = T1[:2]

    rates, sigma, lag = stacked_rates(tracks, 1.5, np.array([True]), PSD)

    np.testing.assert_allclose(rates[0], RATE[:2], atol=1e-12)
    np.testing.assert_allclose(sigma[0], math.sqrt(float(t @ C[:2, :2] @ t) + PSD), rtol=1e-12)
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
    np.testing.assert_array_equal(got.stamp[0], [0.5, 0.5])
    np.testing.assert_array_equal(got.last_seen[0], [-math.inf, -math.inf])
