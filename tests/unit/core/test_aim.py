"""The gimbal's enclosing-cone aim (companion/core/aim.py) against an independent search.

The claim: the axis returned holds every bearing within the returned half-angle, and no
axis holds them in a smaller one. Checked against a dense random search around the answer
and the whole sphere (an axis with a smaller worst angle would show), on random sets of
1-8 bearings in 2-D and 3-D, with masks; and never more room lost than the mean gives.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.aim import aim_axis_batch, enclosing_axis, enclosing_axis_batch
from companion.core.control import gimbal_axis


def _unit(x: np.ndarray) -> np.ndarray:
    out: np.ndarray = x / np.linalg.norm(x, axis=-1, keepdims=True)
    return out


def _worst(axes: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The widest angle (rad) of the bearings u (k, d) from each axis (m, d)."""
    out: np.ndarray = np.arccos(np.clip(axes @ u.T, -1.0, 1.0)).max(axis=-1)
    return out


def _bearings(rng: np.random.Generator, k: int, d: int, spread: float) -> np.ndarray:
    centre = _unit(rng.normal(size=d))
    return _unit(centre + spread * rng.normal(size=(k, d)))


@pytest.mark.parametrize("d", [2, 3])
def test_no_axis_holds_the_bearings_in_a_smaller_cone(d: int) -> None:
    rng = np.random.default_rng(7 + d)
    for _ in range(60):
        u = _bearings(rng, int(rng.integers(1, 9)), d, float(rng.uniform(0.05, 0.4)))
        axis, radius, ok = enclosing_axis_batch(u)
        assert ok and abs(np.linalg.norm(axis) - 1.0) < 1e-12
        assert _worst(axis[None], u)[0] == pytest.approx(float(radius), abs=1e-9)
        near = _unit(axis + rng.normal(size=(3000, d)) * rng.choice([1e-3, 1e-2, 0.1], (3000, 1)))
        anywhere = _unit(rng.normal(size=(3000, d)))
        assert _worst(np.vstack([near, anywhere]), u).min() >= float(radius) - 1e-9
        mean = gimbal_axis(u)
        assert mean is not None and float(radius) <= _worst(mean[None], u)[0] + 1e-12


def test_two_close_landmarks_and_a_far_one_leave_more_room_than_the_mean() -> None:
    # Two bearings 10 deg apart on one side, one 60 deg away: the mean is pulled toward the
    # pair, the enclosing centre sits halfway between the pair's edge and the far one.
    deg = math.radians
    u = np.array([[math.sin(deg(a)), 0.0, math.cos(deg(a))] for a in (-35.0, -25.0, 25.0)])
    axis = enclosing_axis(u)
    mean = gimbal_axis(u)
    assert axis is not None and mean is not None
    assert math.degrees(_worst(axis[None], u)[0]) == pytest.approx(30.0, abs=1e-9)
    assert math.degrees(_worst(mean[None], u)[0]) > 36.0  # the mean sits near -11.7 deg


def test_masked_rows_are_ignored_and_an_empty_mask_is_undefined() -> None:
    rng = np.random.default_rng(3)
    u = _unit(rng.normal(size=(5, 6, 3)) * 0.3 + np.array([0.0, 0.0, 1.0]))
    mask = rng.uniform(size=(5, 6)) > 0.4
    mask[0] = False
    axis, radius, ok = enclosing_axis_batch(u, mask)
    assert not ok[0] and np.all(axis[0] == 0.0) and radius[0] == np.inf
    for e in range(1, 5):
        if mask[e].any():
            want, want_r, _ = enclosing_axis_batch(u[e][mask[e]])
            np.testing.assert_allclose(axis[e], want, atol=1e-12)
            assert radius[e] == pytest.approx(float(want_r), abs=1e-12)
    assert enclosing_axis(np.zeros((0, 3))) is None


def test_aim_axis_batch_dispatches_on_the_rule() -> None:
    u = np.array([[0.6, 0.0, 0.8], [0.5, 0.1, 0.86], [-0.6, 0.0, 0.8]])
    u = _unit(u)
    mean, ok_m = aim_axis_batch("mean", u)
    enc, ok_e = aim_axis_batch("enclosing", u)
    assert ok_m and ok_e
    np.testing.assert_allclose(mean, _unit(u.sum(axis=0)))
    np.testing.assert_allclose(enc, enclosing_axis_batch(u)[0])
    assert float(mean @ enc) < math.cos(math.radians(1.0))
