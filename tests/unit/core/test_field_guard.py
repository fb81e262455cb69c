"""The FOV guard below the margin: ``guard="switch"`` (the general form, docs/interfaces.md:
s = -h(-(delta_min + m))) and ``guard="min"`` (s = min(pull, -h(-(delta_min + m)))).

The pull, the push and the deltas are computed here from the bearings with the formulas of
the general form, not taken from companion.core.field. The closed-loop case is a vehicle
straight below home over four landmarks at the corners of a 12 m square, home 10 m up: the
widest-changing pair is a diagonal, and the height at which its delta is -m is solved here in
closed form (0.102 m below home for m = 0.01), where the switch's field vanishes from the
guard's side while the pull repels.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.field import navigation_field, navigation_field_batch

MARGIN = 0.01


def _units(rng: np.random.Generator, k: int, spread: float) -> np.ndarray:
    u = np.array([0.0, 0.0, 1.0]) + rng.normal(scale=spread, size=(k, 3))
    return np.asarray(u / np.linalg.norm(u, axis=1)[:, None])


def _ramp(x: float, eps: float) -> float:
    return min(1.0, max(0.0, x / eps))


def _pull_push(u: np.ndarray, u_star: np.ndarray, eps: float, m: float
               ) -> tuple[float, float, float]:
    """delta_min, the pull (mean proxy, linear ramp) and the push of the general form."""
    k = len(u)
    deltas = [float(u[i] @ u[j] - u_star[i] @ u_star[j]) for i in range(k) for j in range(i + 1, k)]
    d_min, d_mean = min(deltas), sum(deltas) / len(deltas)
    v = u.sum(0) / np.linalg.norm(u.sum(0))
    v_star = u_star.sum(0) / np.linalg.norm(u_star.sum(0))
    c = float(v @ v_star)
    pull = max(0.0, c) * math.copysign(_ramp(abs(d_mean), eps), d_mean)
    push = -_ramp(-(d_min + m), eps)
    return d_min, pull, push


def test_below_the_margin_min_takes_the_smaller_of_pull_and_push() -> None:
    rng = np.random.default_rng(3)
    seen = {"pull": 0, "push": 0, "above": 0}
    for _ in range(1000):
        k = int(rng.integers(3, 7))
        u_star = _units(rng, k, 0.4)
        u = u_star + rng.normal(scale=float(rng.uniform(0.002, 0.05)), size=u_star.shape)
        u /= np.linalg.norm(u, axis=1)[:, None]
        eps = float(rng.uniform(0.05, 0.3))
        d_min, pull, push = _pull_push(u, u_star, eps, MARGIN)
        got_min = navigation_field(u, u_star, eps, "linear", "mean", MARGIN, guard="min").s
        got_switch = navigation_field(u, u_star, eps, "linear", "mean", MARGIN).s
        if d_min >= -MARGIN:
            seen["above"] += 1
            assert got_min == pytest.approx(pull, abs=1e-12)
            assert got_switch == pytest.approx(pull, abs=1e-12)
        else:
            assert got_switch == pytest.approx(push, abs=1e-12)
            assert got_min == pytest.approx(min(pull, push), abs=1e-12)
            seen["pull" if pull < push else "push"] += 1
    # Both sides of the min and the pull's own branch were exercised.
    assert min(seen.values()) >= 20, seen


@pytest.mark.parametrize("terminal", ["paper", "linear"])
def test_min_is_the_paper_with_the_papers_options(terminal: str) -> None:
    """m = 0 and the minimum's delta: the pull below 0 is -max(0, v.v*) h(-delta) >= -h(-delta),
    so min(pull, push) is the push, bit for bit."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        k = int(rng.integers(2, 8))
        u_star = _units(rng, k, 0.4)
        u = _units(rng, k, 0.5)
        eps = float(rng.uniform(0.01, 0.3))
        a = navigation_field(u, u_star, eps, terminal, "min", 0.0)  # type: ignore[arg-type]
        b = navigation_field(u, u_star, eps, terminal, "min", 0.0, guard="min")  # type: ignore[arg-type]
        np.testing.assert_array_equal(a.f, b.f)
        assert a.s == b.s


def test_min_float_path_equals_the_batch() -> None:
    rng = np.random.default_rng(9)
    for _ in range(100):
        k = int(rng.integers(2, 10))
        u_star = _units(rng, k, 0.4)
        u = u_star + rng.normal(scale=0.05, size=u_star.shape)
        u /= np.linalg.norm(u, axis=1)[:, None]
        one = navigation_field(u, u_star, 0.1, "linear", "mean", MARGIN, tangential_gain=3.0,
                               guard="min")
        batch = navigation_field_batch(u, u_star, 0.1, "linear", "mean", MARGIN,
                                       tangential_gain=3.0, guard="min")
        np.testing.assert_array_equal(one.f, batch.f)
        assert one.s == float(batch.s)


def test_an_unknown_guard_is_refused() -> None:
    u = _units(np.random.default_rng(0), 3, 0.3)
    with pytest.raises(ValueError, match="guard must be"):
        navigation_field(u, u, 0.1, "linear", "mean", MARGIN, guard="push")  # type: ignore[arg-type]


LANDMARKS = np.array([[6.0, 6.0, 0.0], [-6.0, 6.0, 0.0], [-6.0, -6.0, 0.0], [6.0, -6.0, 0.0]])
HOME = np.array([0.0, 0.0, -10.0])  # NED: 10 m above the landmarks


def _bearings(x: np.ndarray) -> np.ndarray:
    d = LANDMARKS[None] - x[:, None]
    return np.asarray(d / np.linalg.norm(d, axis=-1, keepdims=True))


def _stall_offset_m() -> float:
    """How far below home the diagonal pair's delta is -m: at height h over the square's centre
    the diagonal's cosine is 1 - 144 / (72 + h^2) (the adjacent pairs' 1 - 72 / (72 + h^2)
    changes half as fast), so delta_diag(h) = 144 / 172 - 144 / (72 + h^2) = -m."""
    h = math.sqrt(144.0 / (144.0 / 172.0 + MARGIN) - 72.0)
    return 10.0 - h


@pytest.mark.parametrize("guard", ["switch", "min"])
def test_a_soft_law_climbing_to_home_rests_short_on_the_switch_not_with_min(guard: str) -> None:
    """An ideal double integrator a = K f - c w (K 4.4, c 4/s, c_t 6: PX4's law at 3-4 m of
    range) from rest 0.12-0.3 m straight below home, and from two points beside that line."""
    starts = np.array([[0, 0, 0.12], [0, 0, 0.15], [0, 0, 0.2], [0, 0, 0.3],
                       [0.05, 0, 0.15], [0, 0.05, 0.15]])
    x, w = HOME + starts, np.zeros_like(starts)
    u_star = _bearings(HOME[None])[0]
    eps = 0.168  # half of min u_p*.u_q* - cos(100 deg) for this square (section IV-C)
    for _ in range(3000):  # 30 s at 100 Hz
        fb = navigation_field_batch(_bearings(x), u_star, eps, "linear", "mean", MARGIN,
                                    tangential_gain=6.0, guard=guard)  # type: ignore[arg-type]
        w += 0.01 * (4.4 * fb.f - 4.0 * w)
        x += 0.01 * w
    dist = np.linalg.norm(x - HOME, axis=1)
    if guard == "switch":
        # At rest on the boundary delta_min = -m, 0.102 m below home: |delta| max = m there,
        # so an arrival test (|delta| < 0.005 by default) never passes.
        assert _stall_offset_m() == pytest.approx(0.102, abs=5e-4)
        np.testing.assert_allclose(dist, _stall_offset_m(), atol=2e-3)
        np.testing.assert_allclose(fb.delta_abs_max, MARGIN, atol=2e-4)
    else:
        assert np.all(dist < 2e-3), dist
        assert np.all(fb.delta_abs_max < 0.005), fb.delta_abs_max
