"""Peer homing laws: ALV (Lambrinos et al. 1998) and the Tron-Daniilidis 2014 gradient law."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.core.control import DoubleIntegratorGains, double_integrator_accel
from companion.core.homing import HomingParams
from companion.core.types import TrackedBearings
from sim.bench.peers import (
    PEERS,
    PeerLaw,
    alv_direction,
    applies_to,
    law_factory,
    tron_cost,
    tron_direction,
)
from sim.lockstep.laws import FIELD_PRESETS


def bearings(x: np.ndarray, landmarks: np.ndarray) -> np.ndarray:
    d = landmarks - x
    return d / np.linalg.norm(d, axis=1, keepdims=True)


RING = np.array([[10.0 * math.cos(a), 10.0 * math.sin(a), 0.0]
                 for a in np.linspace(0.0, 2.0 * math.pi, 6, endpoint=False)])
HOME = np.array([0.0, 0.0, -8.0])


@pytest.mark.parametrize("offset", [[2.0, 0.0, 0.0], [0.0, -3.0, 0.0], [0.0, 0.0, -4.0],
                                    [0.0, 0.0, 3.0], [1.5, 1.5, -1.0]])
def test_alv_points_home_in_a_symmetric_scene(offset: list[float]) -> None:
    x = HOME + np.array(offset)
    g = alv_direction(bearings(x, RING), bearings(HOME, RING))
    to_home = (HOME - x) / np.linalg.norm(HOME - x)
    cos = float(g @ to_home) / float(np.linalg.norm(g))
    assert cos > 0.9


def test_alv_points_exactly_home_along_the_symmetry_axis() -> None:
    x = HOME + np.array([0.0, 0.0, -5.0])
    g = alv_direction(bearings(x, RING), bearings(HOME, RING))
    np.testing.assert_allclose(g[:2], 0.0, atol=1e-12)
    assert g[2] > 0.0  # down, toward home


def test_alv_is_zero_at_home() -> None:
    u = bearings(HOME, RING)
    np.testing.assert_allclose(alv_direction(u, u), 0.0, atol=1e-15)


@pytest.mark.parametrize("shape", ["angle2", "linear"])
@pytest.mark.parametrize("seed", range(6))
def test_tron_direction_is_minus_the_finite_difference_gradient_of_its_cost(
        shape: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    lms = rng.uniform(-10.0, 10.0, size=(5, 3))
    home = rng.uniform(-10.0, 10.0, size=3)
    x = rng.uniform(-15.0, 15.0, size=3)
    u_star = bearings(home, lms)
    h = 1e-6
    grad = np.array([(tron_cost(x + h * e, lms, u_star, shape)  # type: ignore[arg-type]
                      - tron_cost(x - h * e, lms, u_star, shape)) / (2 * h)  # type: ignore[arg-type]
                     for e in np.eye(3)])
    got = tron_direction(bearings(x, lms), u_star, shape)  # type: ignore[arg-type]
    np.testing.assert_allclose(got, -grad / len(lms), rtol=1e-5, atol=1e-7)


def test_tron_with_linear_cost_is_the_alv() -> None:
    rng = np.random.default_rng(3)
    lms = rng.uniform(-10.0, 10.0, size=(4, 3))
    u, u_star = bearings(rng.uniform(-9, 9, 3), lms), bearings(rng.uniform(-9, 9, 3), lms)
    np.testing.assert_allclose(tron_direction(u, u_star, "linear"), alv_direction(u, u_star),
                               atol=1e-15)


def test_tron_default_cost_differs_from_alv_far_from_home() -> None:
    u_star = bearings(HOME, RING)
    u = bearings(np.array([30.0, 0.0, -2.0]), RING)
    assert np.linalg.norm(tron_direction(u, u_star) - alv_direction(u, u_star)) > 0.05


unit_rows = st.lists(st.tuples(*[st.floats(-1, 1)] * 3), min_size=1, max_size=6)


@given(unit_rows, unit_rows, st.sampled_from(["same", "opposite", "random"]))
@settings(max_examples=200, deadline=None)
def test_peer_directions_are_finite_everywhere(a: list[tuple[float, ...]],
                                               b: list[tuple[float, ...]], kind: str) -> None:
    u = np.array(a, dtype=float)
    u = np.where(np.linalg.norm(u, axis=1, keepdims=True) < 1e-3, [[0.0, 0.0, 1.0]], u)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    if kind == "same":
        u_star = u.copy()
    elif kind == "opposite":
        u_star = -u
    else:
        w = np.resize(np.array(b, dtype=float), u.shape) + 1e-3
        u_star = w / np.linalg.norm(w, axis=1, keepdims=True)
    for g in (alv_direction(u, u_star), tron_direction(u, u_star),
              tron_direction(u, u_star, "linear")):
        assert np.all(np.isfinite(g))
        assert float(np.linalg.norm(g)) <= math.pi**2 / 2 + math.pi + 1e-9  # theta^2/2 u + theta t


def params(u_star: np.ndarray) -> HomingParams:
    ids = tuple(f"L{n}" for n in range(len(u_star)))
    return HomingParams(ids, u_star, math.radians(120.0), 0.05,
                        gains=DoubleIntegratorGains(accel_gain=3.0, damping_per_s=1.2))


def test_peer_law_flies_its_direction_under_the_field_law_limits_and_keeps_diagnostics() -> None:
    u_star = bearings(HOME, RING)
    x = HOME + np.array([3.0, -1.0, -2.0])
    p = params(u_star)
    tracked = TrackedBearings(0.0, p.landmark_ids, bearings(x, RING))
    vel = np.array([0.2, 0.1, -0.1])

    step = PeerLaw(p, tron_direction).step(tracked, vel)

    want = double_integrator_accel(tron_direction(tracked.bearings_ned, u_star), vel, p.gains)
    assert step.accel_ned_m_s2 is not None
    np.testing.assert_allclose(step.accel_ned_m_s2, want, atol=1e-15)
    assert step.field is not None and step.all_visible
    assert step.fov_margin_deg is not None


def test_peer_law_stops_with_fewer_than_two_landmarks() -> None:
    p = params(bearings(HOME, RING))
    tracked = TrackedBearings(0.0, ("L0",), bearings(HOME, RING)[:1])
    step = PeerLaw(p, alv_direction).step(tracked, np.zeros(3))
    assert step.accel_ned_m_s2 is None and step.field is None


def test_law_factory_resolves_field_presets_and_peers() -> None:
    p = params(bearings(HOME, RING))
    for name in (*FIELD_PRESETS, *PEERS):
        law = law_factory(name)(p)
        assert law.step(TrackedBearings(0.0, p.landmark_ids, p.home_bearings), np.zeros(3))
    assert isinstance(law_factory("alv")(p), PeerLaw)
    with pytest.raises(KeyError, match="tron"):
        law_factory("tronn")


def test_peers_skip_unicycle_worlds() -> None:
    assert applies_to("paper", "unicycle") and applies_to("alv", "multicopter")
    assert not applies_to("alv", "unicycle") and not applies_to("tron", "unicycle")
