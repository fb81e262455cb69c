"""The safety filter's barrier and CBF condition against a truth model (companion.core.safety).

The filter's h, h', D and B are checked against finite differences in test_safety.py; this
file checks what ``safety_filter_batch`` builds from them, without its algebra: for each
constraint c, from landmark positions and a double integrator only,

    h_c(x)                        the geometry (angle from the mean bearing, or between two),
    h_c'(x, w) = d/ds h_c(x + s w)  by a central difference,
    B_c = grad_x h_c(x)             (h_c depends on x only, so d h_c'' / d a = grad h_c),
    beta_c = brake_share max_accel |B_c|,  m_c = max(0, -h_c'),
    hb_c = h_c + tau h_c' - m_c^2 / (2 beta_c),   H = -(1/kappa) log sum_c exp(-kappa hb_c)

(the module docstring's definitions), and H' along the truth trajectory x + w t + a t^2 / 2
by a central difference in t, with beta held at its value at t = 0 (as the docstring says
the filter does). The filter's command a must then satisfy the CBF condition
H'(a) + gamma H >= 0 (gamma ``gain_per_s`` where H >= 0, ``recovery_gain_per_s`` below),
with equality and a - a_nom parallel to grad_a H' when it corrects a_nom inside the norm
limit, on the sphere |a| = max_accel when the plane's nearest point is outside it, and
max_accel grad_a H' / |grad_a H'| when no acceleration within the limit meets it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.safety import SafetyBatch, SafetyParams, safety_filter_batch
from companion.core.types import FloatArray

FOV = math.radians(100.0)
A_MAX = 3.0
LANDMARKS = np.array([[6.0, 1.0, 0.0], [-3.0, 5.0, 0.5], [-2.0, -6.0, -0.5], [4.0, -4.0, 0.2]])
DS = 1e-5  # the step of h' = d/ds h(x + s w)
DT = 1e-4  # the step of H' in time


def _h(lm: FloatArray, x: FloatArray, constraint: str, margin: float) -> FloatArray:
    """(cos angle - cos limit) / sin limit per constraint, from positions."""
    diff = lm - x
    u = diff / np.linalg.norm(diff, axis=1)[:, None]
    if constraint == "cone":
        s = u.sum(axis=0)
        limit = FOV / 2 - margin
        cos = u @ (s / np.linalg.norm(s))
    else:
        limit = FOV - margin
        i, j = np.triu_indices(len(u), 1)
        cos = np.sum(u[i] * u[j], axis=1)
    return np.asarray((cos - math.cos(limit)) / math.sin(limit), dtype=np.float64)


def _hdot(lm: FloatArray, x: FloatArray, w: FloatArray, constraint: str, margin: float
          ) -> FloatArray:
    return (_h(lm, x + DS * w, constraint, margin) - _h(lm, x - DS * w, constraint, margin)) / (2 * DS)


def _grad(lm: FloatArray, x: FloatArray, constraint: str, margin: float) -> FloatArray:
    """(c, 3) grad_x h_c by central differences."""
    cols = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1e-6
        cols.append((_h(lm, x + e, constraint, margin) - _h(lm, x - e, constraint, margin)) / 2e-6)
    return np.asarray(np.stack(cols, axis=1), dtype=np.float64)


def _softmin(hb: FloatArray, kappa: float) -> float:
    return float(-np.log(np.sum(np.exp(-kappa * hb))) / kappa)


class Truth:
    """The barrier of one state (x, w) from the geometry alone (module docstring above)."""

    def __init__(self, lm: FloatArray, x: FloatArray, w: FloatArray, p: SafetyParams) -> None:
        self.lm, self.x, self.w, self.p = lm, x, w, p
        self.grad = _grad(lm, x, p.constraint, p.margin_rad)
        self.beta = p.brake_share * A_MAX * np.linalg.norm(self.grad, axis=1)
        self.h = _h(lm, x, p.constraint, p.margin_rad)
        self.hd = _hdot(lm, x, w, p.constraint, p.margin_rad)
        self.hb = self._hb(x, w)
        self.barrier = _softmin(self.hb, 1.0 / p.smoothing_rad)
        self.gamma = p.gain_per_s if self.barrier >= 0 else p.recovery_gain_per_s

    def _hb(self, x: FloatArray, w: FloatArray) -> FloatArray:
        p = self.p
        h = _h(self.lm, x, p.constraint, p.margin_rad)
        hd = _hdot(self.lm, x, w, p.constraint, p.margin_rad)
        m = np.maximum(-hd, 0.0)
        return np.asarray(h + p.reaction_s * hd - m * m / (2 * self.beta), dtype=np.float64)

    def barrier_rate(self, a: FloatArray) -> float:
        """H' along x + w t + a t^2 / 2 (beta held), by a central difference in t."""
        kappa = 1.0 / self.p.smoothing_rad

        def at(t: float) -> float:
            return _softmin(self._hb(self.x + self.w * t + 0.5 * a * t * t, self.w + a * t), kappa)

        return (at(DT) - at(-DT)) / (2 * DT)

    def condition(self, a: FloatArray) -> float:
        """H'(a) + gamma H (>= 0: the CBF condition holds)."""
        return self.barrier_rate(a) + self.gamma * self.barrier

    def condition_gradient(self, a: FloatArray) -> FloatArray:
        """grad_a of the condition (it is affine in a), by differences of unit steps."""
        base = self.condition(a)
        return np.array([self.condition(a + e) - base for e in np.eye(3)])


def _inputs(lm: FloatArray, x: FloatArray, w: FloatArray
            ) -> tuple[FloatArray, FloatArray, FloatArray]:
    diff = lm - x
    r = np.linalg.norm(diff, axis=1)
    u = diff / r[:, None]
    rates = -(w - u * (u @ w)[:, None]) / r[:, None]
    return u, rates, 1.0 / r


def _states(rng: np.random.Generator, n: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Starts around the edge of the cone (about 8.5 m above the landmarks' plane), fast, and
    nominal commands within the limit."""
    x = np.array([0.0, 0.0, -8.0]) + rng.normal(scale=[1.5, 1.5, 1.0], size=(n, 3))
    w = rng.normal(scale=2.0, size=(n, 3))
    a_nom = rng.normal(size=(n, 3))
    a_nom *= (rng.uniform(0.3, A_MAX, n) / np.linalg.norm(a_nom, axis=1))[:, None]
    return x, w, a_nom


def _filter(lm: FloatArray, x: FloatArray, w: FloatArray, a_nom: FloatArray, p: SafetyParams,
            extra: bool = False) -> SafetyBatch:
    """The filter on truth inputs for a batch of states; with ``extra`` a fifth, untracked
    landmark row of garbage (NaN range) that must change nothing."""
    n = len(x)
    rows = [_inputs(lm, x[q], w[q]) for q in range(n)]
    u = np.stack([r[0] for r in rows])
    rates = np.stack([r[1] for r in rows])
    rho = np.stack([r[2] for r in rows])
    mask = np.ones(u.shape[:2], dtype=bool)
    if extra:
        u = np.concatenate([u, np.tile([[[0.6, 0.8, 0.0]]], (n, 1, 1))], axis=1)
        rates = np.concatenate([rates, np.full((n, 1, 3), 0.7)], axis=1)
        rho = np.concatenate([rho, np.full((n, 1), np.nan)], axis=1)
        mask = np.concatenate([mask, np.zeros((n, 1), dtype=bool)], axis=1)
    return safety_filter_batch(a_nom, u, rates, mask, rho, w, np.ones(n, dtype=bool),
                               np.full(n, FOV), np.full(n, A_MAX), p)


def _check(lm: FloatArray, p: SafetyParams, seed: int, n: int, extra: bool = False) -> set[str]:
    """Every state's command against the truth; returns the cases seen."""
    rng = np.random.default_rng(seed)
    x, w, a_nom = _states(rng, n)
    out = _filter(lm, x, w, a_nom, p, extra)
    seen: set[str] = set()
    for q in range(n):
        truth = Truth(lm, x[q], w[q], p)
        a = out.accel_ned_m_s2[q]
        assert bool(out.applies[q])
        np.testing.assert_allclose(out.barrier[q], truth.barrier, atol=1e-6)
        np.testing.assert_allclose(out.margin_rad[q], truth.h.min(), atol=1e-9)
        if np.sort(truth.hb)[1] - truth.hb.min() > 1e-6:
            assert int(out.worst[q]) == int(np.argmin(truth.hb))
        corr = float(np.linalg.norm(a - a_nom[q]))
        np.testing.assert_allclose(out.correction_m_s2[q], corr, atol=1e-12)
        assert bool(out.active[q]) == (corr > 0.0)
        grad = truth.condition_gradient(a)
        scale = 1.0 + abs(truth.gamma * truth.barrier)
        if not bool(out.active[q]):
            assert truth.condition(a_nom[q]) >= -1e-4 * scale
            assert not bool(out.infeasible[q])
            seen.add("nominal")
        elif bool(out.infeasible[q]):
            # No acceleration within the limit meets the condition: the best it can do.
            assert truth.condition(A_MAX * grad / np.linalg.norm(grad)) < 0
            np.testing.assert_allclose(a, A_MAX * grad / np.linalg.norm(grad), atol=1e-4 * A_MAX)
            seen.add("infeasible")
        else:
            np.testing.assert_allclose(truth.condition(a), 0.0, atol=1e-4 * scale)
            assert truth.condition(a_nom[q]) < 0
            corr_dir = (a - a_nom[q]) / corr
            if np.linalg.norm(a) < A_MAX * (1 - 1e-9):
                # Nearest point of the plane: the correction along the condition's gradient.
                np.testing.assert_allclose(corr_dir, grad / np.linalg.norm(grad), atol=1e-4)
                seen.add("plane" if truth.barrier >= 0 else "plane, recovering")
            else:
                # On the rim: |a| = A, and the correction in the span of the gradient and a.
                np.testing.assert_allclose(np.linalg.norm(a), A_MAX, rtol=1e-9)
                normal = np.cross(grad, a)
                assert abs(float(corr_dir @ normal)) <= 1e-4 * np.linalg.norm(normal)
                seen.add("rim")
    return seen


@pytest.mark.parametrize(("constraint", "seed"), [("cone", 4), ("pairwise", 7)])
def test_command_meets_the_cbf_condition_of_the_truth_barrier(constraint: str, seed: int) -> None:
    # The seeds give every case (nominal, plane, rim, infeasible) at least once; the cone's
    # also a correction on the plane from inside the margin band (the recovery gain).
    p = SafetyParams(constraint=constraint)  # type: ignore[arg-type]
    seen = _check(LANDMARKS, p, seed=seed, n=150)
    assert {"nominal", "plane", "rim", "infeasible"} <= seen, seen
    if constraint == "cone":
        assert "plane, recovering" in seen


def test_soft_minimum_of_close_constraints_and_other_settings() -> None:
    # A wide soft minimum (several constraints weigh in), a longer reaction, other gains and
    # braking share: every setting reaches the barrier through the truth's own definition.
    p = SafetyParams(smoothing_rad=math.radians(8.0), reaction_s=0.5, gain_per_s=1.3,
                     recovery_gain_per_s=7.0, brake_share=0.8, margin_rad=math.radians(4.0))
    seen = _check(LANDMARKS, p, seed=1, n=120)
    assert {"nominal", "plane", "plane, recovering", "infeasible"} <= seen, seen


def test_untracked_landmark_changes_nothing() -> None:
    # Three landmarks tracked and a fourth row of garbage not in the mask: the barrier is the
    # three landmarks' (the gimbal axis their mean).
    p = SafetyParams()
    seen = _check(LANDMARKS[:3], p, seed=2, n=60, extra=True)
    assert seen == {"nominal", "plane", "plane, recovering", "rim", "infeasible"}, seen
