"""The safety filter's QP, ``project`` (companion.core.safety), on cases worked by hand.

min |a - a_nom|^2 subject to g . a >= b and |a| <= A: each active set on a problem whose
answer is plain geometry (a half-plane y >= b / |g| and a disk), with g scaled so that a
|g| for |g|^2 (or no division at all) shows, batched as the filter calls it.
"""

from __future__ import annotations

import math

import numpy as np

from companion.core.safety import project


def _one(a_nom: list[float], g: list[float], b: float, limit: float
         ) -> tuple[np.ndarray, bool]:
    a, infeasible = project(np.array(a_nom), np.array(g), np.asarray(b), np.asarray(limit))
    return a, bool(infeasible)


def test_feasible_nominal_is_kept() -> None:
    # 2 * 1 >= 1.5: the constraint does not bind, on its boundary neither.
    a, inf = _one([0.5, 1.0], [0.0, 2.0], 1.5, 3.0)
    np.testing.assert_array_equal(a, [0.5, 1.0])
    assert not inf
    a, inf = _one([0.5, 0.75], [0.0, 2.0], 1.5, 3.0)
    np.testing.assert_array_equal(a, [0.5, 0.75])
    assert not inf


def test_command_on_the_boundary_at_the_limit_is_feasible() -> None:
    # a_nom = (0, 3) meets g . a >= 3 (g = (0, 1)) with equality at |a| = A = 3: the one
    # point of the ball on the plane, and it is feasible: kept, not flagged.
    a, inf = _one([0.0, 3.0], [0.0, 1.0], 3.0, 3.0)
    np.testing.assert_array_equal(a, [0.0, 3.0])
    assert not inf


def test_projection_onto_the_plane_inside_the_ball() -> None:
    # g = (0, 2), b = 2: the plane y = 1; a_nom (1, 0) -> (1, 1), |(1, 1)| < 3.
    a, inf = _one([1.0, 0.0], [0.0, 2.0], 2.0, 3.0)
    np.testing.assert_allclose(a, [1.0, 1.0], rtol=1e-15)
    assert not inf
    # An oblique g in 3-D: the plane x + y = 1 (g = (0.5, 0.5, 0), b = 0.5); a_nom at the
    # origin -> (0.5, 0.5, 0).
    a, inf = _one([0.0, 0.0, 0.0], [0.5, 0.5, 0.0], 0.5, 2.0)
    np.testing.assert_allclose(a, [0.5, 0.5, 0.0], rtol=1e-15)
    assert not inf
    # A negative b (the plane below the origin): a_nom (0, -2) -> (0, -1).
    a, inf = _one([0.0, -2.0], [0.0, 2.0], -2.0, 3.0)
    np.testing.assert_allclose(a, [0.0, -1.0], rtol=1e-15)
    assert not inf


def test_projection_onto_the_rim_of_the_disk() -> None:
    # The plane y = 2 (g = (0, 0.5), b = 1) cuts the ball of radius 3 in the segment
    # |x| <= sqrt(5); a_nom (2.5, 0) projects to (2.5, 2), outside the ball: the rim (sqrt 5, 2).
    a, inf = _one([2.5, 0.0], [0.0, 0.5], 1.0, 3.0)
    np.testing.assert_allclose(a, [math.sqrt(5.0), 2.0], rtol=1e-15)
    assert not inf
    # In 3-D: the plane z = 2, ball radius 3, the disk's radius sqrt 5 around (0, 0, 2);
    # a_nom (2, 2, 0) -> the rim point along (1, 1, 0) / sqrt 2.
    a, inf = _one([2.0, 2.0, 0.0], [0.0, 0.0, 4.0], 8.0, 3.0)
    r = math.sqrt(5.0 / 2.0)
    np.testing.assert_allclose(a, [r, r, 2.0], rtol=1e-15)
    assert not inf


def test_empty_disk_gives_the_best_direction_flagged() -> None:
    # The plane y = 4 misses the ball of radius 3: A g / |g| = (0, 3), infeasible.
    a, inf = _one([1.0, 0.0], [0.0, 0.5], 2.0, 3.0)
    np.testing.assert_allclose(a, [0.0, 3.0], rtol=1e-15)
    assert inf
    a, inf = _one([1.0, 0.0, 0.0], [0.0, 3.0, 4.0], 20.0, 3.0)
    np.testing.assert_allclose(a, [0.0, 1.8, 2.4], rtol=1e-15)
    assert inf


def test_no_gradient() -> None:
    # g = 0: the condition is 0 >= b. b > 0: nothing can meet it (a_nom, flagged); b <= 0:
    # it holds (a_nom, not flagged).
    a, inf = _one([1.0, 2.0], [0.0, 0.0], 0.5, 3.0)
    np.testing.assert_array_equal(a, [1.0, 2.0])
    assert inf
    a, inf = _one([1.0, 2.0], [0.0, 0.0], -0.5, 3.0)
    np.testing.assert_array_equal(a, [1.0, 2.0])
    assert not inf
    # A gradient tiny but nonzero (1e-5, |g|^2 = 1e-10) is still one.
    a, inf = _one([0.0, 0.0], [0.0, 1e-5], 1e-5, 3.0)
    np.testing.assert_allclose(a, [0.0, 1.0], rtol=1e-9)
    assert not inf


def test_batched_rows_are_independent() -> None:
    a_nom = np.array([[0.5, 1.0], [1.0, 0.0], [2.5, 0.0], [1.0, 0.0], [1.0, 2.0]])
    g = np.array([[0.0, 2.0], [0.0, 2.0], [0.0, 0.5], [0.0, 0.5], [0.0, 0.0]])
    b = np.array([1.5, 2.0, 1.0, 2.0, 0.5])
    limit = np.full(5, 3.0)
    a, inf = project(a_nom, g, b, limit)
    np.testing.assert_allclose(a, [[0.5, 1.0], [1.0, 1.0], [math.sqrt(5.0), 2.0], [0.0, 3.0],
                                   [1.0, 2.0]], rtol=1e-15)
    np.testing.assert_array_equal(inf, [False, False, False, True, True])
    # Each row's own limit: the second row in a ball of radius 1.2 reaches the rim.
    a, _ = project(a_nom[:2], g[:2], b[:2], np.array([3.0, 1.2]))
    np.testing.assert_allclose(a[1], [math.sqrt(1.2**2 - 1.0), 1.0], rtol=1e-15)
