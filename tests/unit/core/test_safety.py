"""The FOV safety filter (companion.core.safety, issue 13).

Expected values come from an independent truth simulation (landmark positions, a double
integrator, bearings recomputed from positions, derivatives by finite differences) or from
a brute-force search, never from the filter's own formulas.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from companion.core.safety import (
    SafetyFilter,
    SafetyParams,
    constraint_terms,
    project,
    range_update_batch,
    safety_filter_batch,
)
from companion.core.types import TrackedBearings

FOV = math.radians(100.0)
LANDMARKS = np.array([[6.0, 1.0, 0.0], [-3.0, 5.0, 0.5], [-2.0, -6.0, -0.5], [4.0, -4.0, 0.2]])


def _truth(x: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bearings, their rates and 1 / range from positions (the truth, no filter maths)."""
    diff = LANDMARKS - x
    r = np.linalg.norm(diff, axis=1)
    u = diff / r[:, None]
    rates = -(w - u * (u @ w)[:, None]) / r[:, None]
    return u, rates, 1.0 / r


def _h(x: np.ndarray, constraint: str, margin: float) -> np.ndarray:
    """The constraint values at x, computed from the geometry: (cos angle - cos limit) /
    sin limit, angle from the mean bearing (cone) or between two bearings (pairwise)."""
    diff = LANDMARKS - x
    u = diff / np.linalg.norm(diff, axis=1)[:, None]
    if constraint == "cone":
        axis = u.sum(axis=0) / np.linalg.norm(u.sum(axis=0))
        limit = FOV / 2 - margin
        return (u @ axis - math.cos(limit)) / math.sin(limit)
    limit = FOV - margin
    i, j = np.triu_indices(len(u), 1)
    return (np.sum(u[i] * u[j], axis=1) - math.cos(limit)) / math.sin(limit)


@pytest.mark.parametrize("constraint", ["cone", "pairwise"])
def test_constraint_terms_match_finite_differences_of_the_truth(constraint: str) -> None:
    p = SafetyParams(constraint=constraint)  # type: ignore[arg-type]
    rng = np.random.default_rng(3)
    for _ in range(5):
        x0 = np.array([0.0, 0.0, -8.0]) + rng.normal(scale=1.5, size=3)
        w = rng.normal(scale=1.5, size=3)
        a = rng.normal(scale=2.0, size=3)
        u, rates, rho = _truth(x0, w)
        h, hd, drift, gain, valid, defined = constraint_terms(
            u, rates, np.ones(len(u), dtype=bool), rho, w, FOV, p)
        assert valid.all() and bool(defined)
        dt = 1e-3

        def at(t: float, x0: np.ndarray = x0, w: np.ndarray = w, a: np.ndarray = a) -> np.ndarray:
            return _h(x0 + w * t + 0.5 * a * t * t, constraint, p.margin_rad)

        h0, hp, hm = at(0.0), at(dt), at(-dt)
        np.testing.assert_allclose(h, h0, atol=1e-12)
        np.testing.assert_allclose(hd, (hp - hm) / (2 * dt), atol=1e-5)
        np.testing.assert_allclose(drift + gain @ a, (hp - 2 * h0 + hm) / dt**2, atol=2e-4)


def _brute(a_nom: np.ndarray, g: np.ndarray, b: float, limit: float,
           rng: np.random.Generator) -> float:
    """min |a - a_nom| over dense samples of {|a| <= A, g . a >= b} (inf if none)."""
    d = len(a_nom)
    z = rng.normal(size=(400_000, d))
    z /= np.linalg.norm(z, axis=1)[:, None]
    pts = z * (limit * rng.uniform(size=(len(z), 1)) ** (1.0 / d))
    # Points on the sphere and on the plane too, where the optimum usually lies.
    pts = np.vstack([pts, z * limit])
    if g @ g > 0:
        t = rng.normal(size=(200_000, d))
        t -= np.outer(t @ g, g) / (g @ g)
        plane = b * g / (g @ g) + t * rng.uniform(0, 2 * limit, size=(len(t), 1)) / np.maximum(
            np.linalg.norm(t, axis=1), 1e-12)[:, None]
        pts = np.vstack([pts, plane[np.linalg.norm(plane, axis=1) <= limit]])
    ok = pts @ g >= b - 1e-12
    if not ok.any():
        return math.inf
    return float(np.min(np.linalg.norm(pts[ok] - a_nom, axis=1)))


@pytest.mark.parametrize("d", [2, 3])
def test_project_is_the_brute_force_optimum(d: int) -> None:
    rng = np.random.default_rng(d)
    limit = 3.0
    for _ in range(12):
        a_nom = rng.normal(size=d)
        a_nom *= rng.uniform(0, limit) / np.linalg.norm(a_nom)
        g = rng.normal(size=d)
        b = float(rng.uniform(-2.0, 4.0) * np.linalg.norm(g))
        a, infeasible = project(a_nom, g, np.asarray(b), np.asarray(limit))
        best = _brute(a_nom, g, b, limit, rng)
        if math.isinf(best):
            assert bool(infeasible)
            np.testing.assert_allclose(a, limit * g / np.linalg.norm(g), atol=1e-12)
            continue
        assert not bool(infeasible)
        assert float(g @ a) >= b - 1e-9
        assert float(np.linalg.norm(a)) <= limit + 1e-9
        dist = float(np.linalg.norm(a - a_nom))
        assert dist <= best + 1e-9
        assert dist >= best - 0.03 * limit


def test_filtered_command_never_exceeds_the_norm_limit() -> None:
    rng = np.random.default_rng(7)
    n = 500
    x = np.array([0.0, 0.0, -6.0]) + rng.normal(scale=3.0, size=(n, 3))
    w = rng.normal(scale=2.0, size=(n, 3))
    diff = LANDMARKS[None] - x[:, None]
    r = np.linalg.norm(diff, axis=2)
    u = diff / r[..., None]
    rates = -(w[:, None] - u * np.sum(u * w[:, None], axis=2)[..., None]) / r[..., None]
    a_nom = rng.normal(size=(n, 3))
    a_nom *= (rng.uniform(0, 3.0, n) / np.linalg.norm(a_nom, axis=1))[:, None]
    out = safety_filter_batch(a_nom, u, rates, np.ones((n, 4), dtype=bool), 1.0 / r, w,
                              np.ones(n, dtype=bool), np.full(n, FOV), np.full(n, 3.0),
                              SafetyParams())
    assert out.active.any() and out.infeasible.any()  # both branches are exercised
    assert np.all(np.linalg.norm(out.accel_ned_m_s2, axis=1) <= 3.0 * (1 + 1e-9))


def test_still_vehicle_learns_no_range_and_keeps_a_safe_command() -> None:
    x = np.array([0.0, 0.0, -8.0])
    u, rates, _ = _truth(x, np.zeros(3))
    mask = np.ones(4, dtype=bool)
    rho = np.full(4, 0.2)
    var = np.full(4, 0.01)
    new_rho, new_var = range_update_batch(rho, var, 0.02, u, rates, np.full(4, 0.01), mask,
                                          np.zeros(3), np.zeros((4, 3)), np.full(4, 0.2),
                                          SafetyParams())
    # No parallax, no closing speed: the estimate stays; its variance does not shrink.
    np.testing.assert_allclose(new_rho, rho)
    assert np.all(new_var >= var)
    out = safety_filter_batch(np.zeros(3), u, rates, mask, new_rho, np.zeros(3),
                              np.asarray(True), np.asarray(FOV), np.asarray(3.0), SafetyParams())
    assert not bool(out.active)
    np.testing.assert_array_equal(out.accel_ned_m_s2, np.zeros(3))


def test_range_estimate_converges_from_parallax() -> None:
    x = np.array([0.0, 0.0, -8.0])
    w = np.array([1.0, 0.5, 0.0])
    rho = np.full(4, np.nan)
    var = np.full(4, np.nan)
    mask = np.ones(4, dtype=bool)
    p = SafetyParams()
    dt = 0.02
    for n in range(150):
        u, rates, truth = _truth(x, w)
        rho, var = range_update_batch(rho, var, 0.0 if n == 0 else dt, u, rates,
                                      np.full(4, 0.005), mask, w, np.tile(w, (4, 1)),
                                      np.full(4, 0.1), p)
        x = x + w * dt
    _, _, truth = _truth(x - w * dt, w)
    np.testing.assert_allclose(rho, truth, rtol=0.05)


def _fly(params: SafetyParams | None, x0: np.ndarray, w0: np.ndarray, push: np.ndarray,
         seconds: float = 4.0) -> float:
    """A truth double integrator at 50 Hz pushed by ``push`` (the nominal command), filtered
    by the filter (exact bearings, rates, ranges) or not; the worst landmark's angle from
    the mean bearing over the flight minus fov / 2, degrees (> 0: out of the cone)."""
    x, w = x0.copy(), w0.copy()
    worst = -math.inf
    dt = 0.02
    for _ in range(int(seconds / dt)):
        u, rates, rho = _truth(x, w)
        axis = u.sum(axis=0) / np.linalg.norm(u.sum(axis=0))
        worst = max(worst, math.degrees(float(np.arccos(np.clip(u @ axis, -1, 1)).max())
                                        - FOV / 2))
        a = push
        if params is not None:
            a = safety_filter_batch(push, u, rates, np.ones(4, dtype=bool), rho, w,
                                    np.asarray(True), np.asarray(FOV), np.asarray(3.0),
                                    params).accel_ned_m_s2
        for _ in range(10):
            w = w + a * dt / 10
            x = x + w * dt / 10
    return worst


def _edge_start() -> tuple[np.ndarray, np.ndarray]:
    """A start about 6.5 deg inside the cone, and the outward (widening) unit direction:
    lower toward the landmarks' plane, which spreads the bearings."""
    x = np.array([0.0, 0.0, -8.5])
    u, _, _ = _truth(x, np.zeros(3))
    axis = u.sum(axis=0) / np.linalg.norm(u.sum(axis=0))
    inside = FOV / 2 - float(np.arccos(np.clip(u @ axis, -1, 1)).max())
    assert math.radians(3.0) < inside < math.radians(9.0), math.degrees(inside)
    return x, np.array([0.0, 0.0, 1.0])


def test_filter_keeps_the_cone_where_the_unfiltered_push_leaves_it() -> None:
    # 6.5 deg inside, 2.5 m/s outward and pushed outward at the full 3 m/s^2: the stopping
    # distance alone (about 1 m) is most of the room, so the barrier must start braking at
    # once (h + tau h' alone, without the braking distance, lets it 0.5 deg into its margin).
    x0, out = _edge_start()
    push = 3.0 * out
    assert _fly(None, x0, 2.5 * out, push) > 1.0  # the nominal command leaves the cone
    p = SafetyParams()
    assert _fly(p, x0, 2.5 * out, push) <= -math.degrees(p.margin_rad) + 0.2


def test_safety_filter_step_tracked_reports_what_it_did() -> None:
    x0, out = _edge_start()
    u, rates, _ = _truth(x0, 1.5 * out)
    sf = SafetyFilter(SafetyParams(), ("A", "B", "C", "D"), 3, FOV, 3.0)
    tracked = TrackedBearings(stamp_s=0.0, landmark_ids=("A", "B", "C", "D"), bearings_ned=u,
                              rates_ned=rates, rate_sigma=np.full(4, 0.01),
                              rate_lag_s=np.full(4, 0.1))
    step = sf.step_tracked(tracked, 1.5 * out, 3.0 * out)
    assert step.active and step.correction_m_s2 > 0.5
    assert step.accel_ned_m_s2 is not None and float(step.accel_ned_m_s2 @ out) < 3.0
    assert step.margin_deg is not None and step.worst in ("A", "B", "C", "D")
    off = SafetyFilter(replace(SafetyParams(), enabled=False), ("A", "B", "C", "D"), 3, FOV, 3.0)
    passed = off.step_tracked(tracked, 1.5 * out, 3.0 * out)
    assert not passed.active
    np.testing.assert_array_equal(passed.accel_ned_m_s2, 3.0 * out)
