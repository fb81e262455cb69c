"""One vehicle's inertial velocity filter without numpy's per-call overhead (issue 22's budget).

:class:`companion.core.inertial_velocity.InertialVelocity` runs every control tick of a PX4
mission (``control.velocity_source: bearings_inertial``); its batched code, written for the
batched engine's N vehicles, costs about 300 us of CPU a tick at k = 4 on one vehicle
(bench/step_parts.py --px4), mostly numpy's per-call overhead on 3-vectors and 0-d arrays and
three ``np.kron`` calls a tick. For one vehicle (shape (), ``homing fly`` and the scalar
lockstep engine) the class calls these helpers instead. They compute **bitwise** what the
batched code computes for one vehicle:

- the tick's scalars (the step, the gap, the lag model's factor, the gates) are Python floats
  doing the same IEEE operations in the same order (``+ - * /`` and ``sqrt`` are correctly
  rounded in both; ``exp`` and ``arccos`` stay numpy's);
- the matrix products, the solves, the inverse and the eigenvalues stay the same numpy calls
  on the same arrays (BLAS and LAPACK round as they round);
- :func:`kron_eye` builds ``np.kron(m, np.eye(d))`` by the same element-wise products;
- sums over landmarks follow numpy's order (:func:`companion.core.estimator_one.sum_numpy`).

What it skips is only work whose result is discarded: the prediction of a filter that does not
run, the eigenvalue and the covariance of a measurement that a cheaper gate already refused.
tests/unit/core/test_inertial_velocity_one.py compares every state and output with the batched
code to the bit over random inputs (Hypothesis).
"""

from __future__ import annotations

import math

import numpy as np

from companion.core.estimator_one import sum_numpy
from companion.core.types import FloatArray


def kron_eye(m: FloatArray, d: int) -> FloatArray:
    """``np.kron(m, np.eye(d))`` for a 2-D ``m`` (the same products m_ij * I_ab, so the same
    bits, signed zeros included), (rows d, cols d)."""
    rows, cols = m.shape
    out: FloatArray = (m[:, None, :, None] * np.eye(d)[None, :, None, :]).reshape(rows * d,
                                                                                cols * d)
    return out


def predict_matrices(f1: FloatArray, g1: FloatArray, q1: FloatArray, q_scale: float,
                     d: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The filter's transition F (n, n), input G (n, d) and process noise Q (n, n) over one
    step, n = 3 d + 1, from one axis's ``f1`` (3, 3), ``g1`` (3,), ``q1`` (3, 3) and the scale
    state's noise ``q_scale`` (its F entry 1), as the batched prediction assembles them."""
    n = 3 * d + 1
    f = np.zeros((n, n))
    f[:3 * d, :3 * d] = kron_eye(f1, d)
    f[3 * d, 3 * d] = 1.0
    g = np.zeros((n, d))
    g[:3 * d] = kron_eye(g1[:, None], d)
    q = np.zeros((n, n))
    q[:3 * d, :3 * d] = kron_eye(q1, d)
    q[3 * d, 3 * d] = q_scale
    return f, g, q


def learnt_rows(mask: list[bool], rho: list[float], var: list[float],
                max_rel_sigma: float) -> list[bool]:
    """Per landmark: tracked, its inverse range started and positive, and its 1-sigma at most
    ``max_rel_sigma`` of it (the batched step's ``learnt``)."""
    out = []
    for m, r, v in zip(mask, rho, var, strict=True):
        ok = (m and math.isfinite(r) and r > 0.0 and math.isfinite(v)
              and math.sqrt(max(v, 0.0)) <= max_rel_sigma * r)
        out.append(bool(ok))
    return out


def mean_rho(have: list[bool], rho: list[float]) -> tuple[int, float]:
    """(how many rows of ``have``, the mean of ``rho`` over them: numpy's sum of the rows with
    the others 0, over max(count, 1)), as the batched ``gain_scale``."""
    count = sum(have)
    total = sum_numpy([r if h else 0.0 for h, r in zip(have, rho, strict=True)])
    return count, total / max(count, 1)


_EYES: dict[int, FloatArray] = {}
_DIAGONALS: dict[int, tuple[np.ndarray, np.ndarray]] = {}
_KRON_INDEX: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}


def eye(d: int) -> FloatArray:
    """``np.eye(d)``, one shared read-only array."""
    out = _EYES.get(d)
    if out is None:
        out = _EYES[d] = np.eye(d)
        out.flags.writeable = False
    return out


def diagonal(d: int) -> tuple[np.ndarray, np.ndarray]:
    """The index of a (d, n) array's first d diagonal entries."""
    out = _DIAGONALS.get(d)
    if out is None:
        out = _DIAGONALS[d] = (np.arange(d), np.arange(d))
    return out


def _kron_index(d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where :func:`kron_eye` puts the entries of a (3, 3) (rows, cols: m_ij on the diagonal
    of block (i, j)) and of a (3, 1) (rows, cols: g_i on the diagonal of block (i, 0))."""
    out = _KRON_INDEX.get(d)
    if out is None:
        out = _KRON_INDEX[d] = (
            np.array([i * d + a for i in range(3) for j in range(3) for a in range(d)]),
            np.array([j * d + a for i in range(3) for j in range(3) for a in range(d)]),
            np.array([i * d + a for i in range(3) for a in range(d)]),
            np.array([a for i in range(3) for a in range(d)]))
    return out


def _positive(values: list[float]) -> bool:
    """Every value finite with its sign bit clear (+0.0 included): m_ij * 0.0 is then +0.0."""
    return all(math.isfinite(v) and math.copysign(1.0, v) > 0.0 for v in values)


def predict_matrices_fast(f1: FloatArray, g1: FloatArray, q1: FloatArray, q_scale: float,
                          d: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`predict_matrices` with the entries placed by index instead of ``np.kron``'s
    products: the same arrays where every entry of ``f1``, ``g1`` and ``q1`` is finite and
    not negative (a kron's off-diagonal m_ij * 0.0 is then +0.0, as ``np.zeros`` has it, and
    m_ij * 1.0 is m_ij); otherwise :func:`predict_matrices` itself."""
    fl, gl, ql = f1.ravel().tolist(), g1.tolist(), q1.ravel().tolist()
    if not _positive(fl + gl + ql):
        return predict_matrices(f1, g1, q1, q_scale, d)
    n = 3 * d + 1
    rows, cols, grows, gcols = _kron_index(d)
    f = np.zeros((n, n))
    f[rows, cols] = [v for v in fl for _ in range(d)]
    f[3 * d, 3 * d] = 1.0
    g = np.zeros((n, d))
    g[grows, gcols] = [v for v in gl for _ in range(d)]
    q = np.zeros((n, n))
    q[rows, cols] = [v for v in ql for _ in range(d)]
    q[3 * d, 3 * d] = q_scale
    return f, g, q


def clipped_cosines(u: FloatArray, home: FloatArray, rows: list[bool]) -> list[float]:
    """clip(u_j . u*_j, -1, 1) for the ``rows`` that are True: the dot product summed as numpy
    sums a short last axis (:func:`sum_numpy`), the clip as ``np.clip`` (a NaN stays NaN)."""
    out = []
    for uj, hj, ok in zip(u.tolist(), home.tolist(), rows, strict=True):
        if ok:
            c = sum_numpy([a * b for a, b in zip(uj, hj, strict=True)])
            out.append(min(max(c, -1.0), 1.0))
    return out
