"""The bearing tracker with every landmark's filter stacked: ``tracker.engine: stacked``.

The same filter as :class:`companion.core.tracker.BearingTracker` (the module
docstring there is the model: constant-rate state, Q(dt), R at the predicted
bearing with the radial floor, the chi-square gate, tentative -> confirmed ->
held -> dropped), with the per-landmark filterpy calls replaced by one batch
of numpy operations over all landmarks of a frame:

- predict: x <- F(dt_i) x, P <- F P F^T + Q(dt_i), each landmark i with its own
  dt_i (a landmark missed for a few frames predicts further);
- update: S = H P H^T + R, K = P H^T S^-1, x <- x + K y and
  P <- P - K S K^T, on the blocks of P = [[A, B], [B^T, C]] (H = [I, 0]); for
  the optimal gain this is filterpy's Joseph form
  (I - K H) P (I - K H)^T + K R K^T, with fewer products (A and C are
  re-symmetrised).

The two engines agree to rounding (``tests/unit/core/test_stacked_tracker.py``
runs both on long random sequences with noise, dropouts, false detections,
outliers and jittered stamps: the same gate decisions, the same counters, the
same estimates within 1e-9). ``stacked`` is the mission default (issue 22: faster at every
k, and the companion then never imports filterpy, which imports SciPy: seconds of start-up
on a small computer); ``filterpy`` stays selectable as the reference implementation
(issue 4; ``bench/speed.py`` measures both).

One behaviour differs, on a path no camera takes: a detection whose dimension
(2 or 3) differs from the tracks' restarts every track in the new dimension,
where the per-landmark tracker restarts only that landmark's.

The filter's maths are module functions on :class:`StackedTracks`, arrays with
any leading batch shape: ``(n, ...)`` for one tracker (this class), ``(N, n, ...)``
for N episodes at once (the batched lockstep engine, :mod:`sim.lockstep.batched`),
so one implementation serves both.

Time is data: frame stamps and control times are passed in, never read here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import lru_cache

import numpy as np

from companion.core.batchops import count_last, dot_last, norm_last
from companion.core.tracker import RADIAL_FLOOR, TrackerParams, predict_floats
from companion.core.types import BearingFrame, FloatArray, TrackedBearings


@dataclass
class StackedTracks:
    """Every landmark's filter, stacked over a leading shape L (``(n,)`` for one tracker,
    ``(N, n)`` for N episodes): state x = [u, u_dot] and P = [[A, B], [B^T, C]].

    Attributes
    ----------
    u, w : FloatArray
        Bearing and bearing rate, (L, d).
    a, b, c : FloatArray
        Covariance blocks, (L, d, d).
    stamp : FloatArray
        Time of each filter's state, s, (L).
    last_seen : FloatArray
        Stamp of the last accepted measurement, s (-inf: never), (L).
    hits : np.ndarray
        Accepted measurements since the track started, (L) int.
    confirmed, active : np.ndarray
        (L) bool.
    """

    u: FloatArray
    w: FloatArray
    a: FloatArray
    b: FloatArray
    c: FloatArray
    stamp: FloatArray
    last_seen: FloatArray
    hits: np.ndarray
    confirmed: np.ndarray
    active: np.ndarray

    @classmethod
    def empty(cls, shape: tuple[int, ...], d: int) -> StackedTracks:
        """No track yet, for landmarks of leading shape ``shape`` and bearings of dimension d."""
        return cls(
            u=np.zeros((*shape, d)), w=np.zeros((*shape, d)), a=np.zeros((*shape, d, d)),
            b=np.zeros((*shape, d, d)), c=np.zeros((*shape, d, d)), stamp=np.zeros(shape),
            last_seen=np.full(shape, -math.inf), hits=np.zeros(shape, dtype=np.int64),
            confirmed=np.zeros(shape, dtype=bool), active=np.zeros(shape, dtype=bool),
        )

    def take(self, rows: np.ndarray) -> StackedTracks:
        """The tracks of the episodes ``rows`` (an index along the first axis)."""
        return StackedTracks(**{f.name: getattr(self, f.name)[rows] for f in fields(self)})


def stacked_noise(u: FloatArray, sigma: FloatArray) -> FloatArray:
    """R for each bearing of ``u`` (..., d), each with its sigma (...): shape (..., d, d)."""
    d = u.shape[-1]
    n = norm_last(u)
    unit = u / np.where(n > 1e-12, n, 1.0)[..., None]
    outer = unit[..., :, None] * unit[..., None, :]
    s2 = (sigma * sigma)[..., None, None]
    r: FloatArray = s2 * (_eye(d) + (RADIAL_FLOOR - 1.0) * outer)
    return r


def symmetric_inverse(s: FloatArray) -> FloatArray:
    """The inverse of each symmetric matrix of ``s`` (..., d, d): the adjugate over the
    determinant for d = 2 and 3 (as :func:`companion.core.tracker.mahalanobis2`), LAPACK
    otherwise. For thousands of 3 x 3 blocks this is ten times faster than
    :func:`numpy.linalg.inv`, which calls LAPACK once per block."""
    d = s.shape[-1]
    if d == 3:
        a, b, c = s[..., 0, 0], s[..., 0, 1], s[..., 0, 2]
        e, f, i = s[..., 1, 1], s[..., 1, 2], s[..., 2, 2]
        m00, m01, m02 = e * i - f * f, c * f - b * i, b * f - c * e
        m11, m12, m22 = a * i - c * c, b * c - a * f, a * e - b * b
        r = 1.0 / (a * m00 + b * m01 + c * m02)
        adj = np.stack([m00, m01, m02, m01, m11, m12, m02, m12, m22], axis=-1)
    elif d == 2:
        a, b, e = s[..., 0, 0], s[..., 0, 1], s[..., 1, 1]
        r = 1.0 / (a * e - b * b)
        adj = np.stack([e, -b, -b, a], axis=-1)
    else:
        return np.asarray(np.linalg.inv(s), dtype=np.float64)
    inv: FloatArray = (adj * r[..., None]).reshape(s.shape)
    return inv


@lru_cache(maxsize=4)
def _eye(d: int) -> FloatArray:
    e = np.eye(d)
    e.setflags(write=False)
    return e


def stacked_expire(tracks: StackedTracks, t_s: float, hold_s: float | FloatArray) -> None:
    """A new frame at ``t_s``: tracks with no accepted measurement for longer than ``hold_s``
    (scalar, or one per episode of shape L[:-1]) are dropped."""
    hold = np.asarray(hold_s, dtype=np.float64)[..., None] if np.ndim(hold_s) else hold_s
    tracks.active &= ~(t_s - tracks.last_seen > hold)


def stacked_apply(
    tracks: StackedTracks,
    z: FloatArray,
    seen: np.ndarray,
    sigma: FloatArray,
    t_s: float,
    rate_psd: float,
    init_rate_std: float,
    confirm_frames: int,
    gate: float,
) -> tuple[np.ndarray, np.ndarray]:
    """At most one detection per landmark at ``t_s``: start, or predict-gate-update (in place).

    ``z`` (L, d) the detections where ``seen`` (L), each with its ``sigma`` (L). Every
    step runs on all rows at once (an operation costs about the same for 4 rows as for
    1); masks pick which rows take the result. Returns, per leading shape L[:-1], the
    measurements used and the ones the gate rejected.
    """
    old = seen & tracks.active
    fresh = seen & ~tracks.active
    # Predict rows in ``old`` to t: F = [[I, dt I], [0, I]] on the blocks, plus Q(dt).
    dt = np.where(old, np.round(t_s - tracks.stamp, 9), 0.0)  # as tracker.transition rounds
    q = rate_psd
    d = z.shape[-1]
    eye = _eye(d)
    dt1 = dt[..., None, None]
    a, b, c = tracks.a, tracks.b, tracks.c
    bt = np.swapaxes(b, -1, -2)
    a = a + dt1 * (b + bt) + (dt1 * dt1) * c + (q / 3.0) * (dt1 * dt1 * dt1) * eye
    b = b + dt1 * c + (q / 2.0) * (dt1 * dt1) * eye
    c = c + (q * dt1) * eye
    u = tracks.u + dt[..., None] * tracks.w
    w = tracks.w
    # Gate on y^T S^-1 y with S = A + R (H = [I, 0]).
    r = stacked_noise(u, sigma)
    y = z - u
    s_inv = symmetric_inverse(a + r)
    s_inv_y = (s_inv @ y[..., None])[..., 0]
    m2 = dot_last(y, s_inv_y)
    ok = old & (m2 <= gate)
    rejected = old & ~ok
    # The Kalman update on the blocks: K = P H^T S^-1 = [A S^-1; B^T S^-1], x + K y,
    # P - K S K^T (= filterpy's Joseph form (I - K H) P (I - K H)^T + K R K^T for this,
    # the optimal, gain): A - K_top A, B - K_top B, C - K_bot B; A and C re-symmetrised.
    bt = np.swapaxes(b, -1, -2)
    k_top = a @ s_inv
    k_bot = bt @ s_inv
    u_new = u + (a @ s_inv_y[..., None])[..., 0]
    w_new = w + (bt @ s_inv_y[..., None])[..., 0]
    a_new = a - k_top @ a
    a_new = 0.5 * (a_new + np.swapaxes(a_new, -1, -2))
    b_new = b - k_top @ b
    c_new = c - k_bot @ b
    c_new = 0.5 * (c_new + np.swapaxes(c_new, -1, -2))
    # Commit: updated where the gate passed, predicted where it failed, restarted where
    # new (or where a tentative track's measurement failed the gate).
    restart = fresh | (rejected & ~tracks.confirmed)
    keep_pred = rejected & ~restart
    if ok.all():
        tracks.u, tracks.w, tracks.a, tracks.b, tracks.c = u_new, w_new, a_new, b_new, c_new
    else:
        for dst, upd in ((tracks.u, u_new), (tracks.w, w_new)):
            np.copyto(dst, upd, where=ok[..., None])
        for dst3, upd3 in ((tracks.a, a_new), (tracks.b, b_new), (tracks.c, c_new)):
            np.copyto(dst3, upd3, where=ok[..., None, None])
    if keep_pred.any():
        tracks.u[keep_pred], tracks.a[keep_pred] = u[keep_pred], a[keep_pred]
        tracks.b[keep_pred], tracks.c[keep_pred] = b[keep_pred], c[keep_pred]
    if restart.any():
        tracks.u[restart] = z[restart]
        tracks.w[restart] = 0.0
        tracks.a[restart] = stacked_noise(z[restart], sigma[restart])
        tracks.b[restart] = 0.0
        tracks.c[restart] = init_rate_std**2 * eye
    tracks.stamp[seen] = t_s
    tracks.last_seen[ok | restart] = t_s
    tracks.hits[ok] += 1
    tracks.hits[restart] = 1
    tracks.confirmed[ok] |= tracks.hits[ok] >= confirm_frames
    tracks.confirmed[restart] = confirm_frames <= 1
    tracks.active |= restart
    return count_last(ok) + count_last(fresh), count_last(rejected)


def stacked_usable(tracks: StackedTracks, control_time_s: float,
                   hold_s: float | FloatArray) -> np.ndarray:
    """Confirmed tracks refreshed within ``hold_s`` of ``control_time_s``, (L) bool."""
    hold = np.asarray(hold_s, dtype=np.float64)[..., None] if np.ndim(hold_s) else hold_s
    out: np.ndarray = tracks.active & tracks.confirmed & (control_time_s - tracks.last_seen <= hold)
    return out


def stacked_estimate(tracks: StackedTracks, control_time_s: float,
                     usable: np.ndarray) -> FloatArray:
    """The usable tracks' bearings predicted to ``control_time_s``, unit rows (L, d); other
    rows 0. The filters are not changed."""
    u = tracks.u + (control_time_s - tracks.stamp)[..., None] * tracks.w
    n = norm_last(u)[..., None]
    out: FloatArray = np.where(usable[..., None], u / np.where(usable[..., None], n, 1.0), 0.0)
    return out


def _tangential(m: FloatArray, unit: FloatArray) -> FloatArray:
    """The mean of a (..., d, d) block over the plane orthogonal to ``unit`` (..., d):
    (tr m - u^T m u) / (d - 1)."""
    d = m.shape[-1]
    trace = m[..., 0, 0] + m[..., 1, 1] + (m[..., 2, 2] if d == 3 else 0.0)
    mu = dot_last(m, unit[..., None, :])  # (m u) row by row
    out: FloatArray = (trace - dot_last(unit, mu)) / (d - 1)
    return out


def stacked_rates(tracks: StackedTracks, control_time_s: float, usable: np.ndarray,
                  rate_psd: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The usable tracks' bearing rates at ``control_time_s``: (rates (L, d), sigma (L),
    lag (L)).

    - rate: of the unit estimate u_hat = u_p / |u_p|, u_p = u + dt w (what
      :func:`stacked_estimate` returns): P(u_hat) w / |u_p|, tangent to u_hat;
    - sigma: its 1-sigma per tangent axis, sqrt of the rate covariance C's mean over the
      tangent plane plus rate_psd dt (C predicted to the control time);
    - lag: how far the rate lags the true rate while the bearing accelerates, s. A
      constant-rate filter updated every T with gains alpha = A / (A + R) and
      beta = T B / (A + R) (A, B the position and cross covariance, tangent means) reports,
      under a constant bearing acceleration, the rate of T (alpha / beta - 1/2) = A / B - T/2
      ago (the alpha-beta filter's steady velocity bias over the acceleration); A / B is
      returned (T / 2, 17 ms at 30 Hz, is left in: the frame rate is the camera's, not the
      tracker's). Infinite while B <= 0 (a new track knows no rate).

    Rows not usable are 0 (sigma 0, lag 0). The filters are not changed.
    """
    dt = control_time_s - tracks.stamp
    u = tracks.u + dt[..., None] * tracks.w
    n = norm_last(u)
    safe = np.where(usable, n, 1.0)
    unit = u / safe[..., None]
    w = tracks.w
    tangent = w - unit * dot_last(unit, w)[..., None]
    rates: FloatArray = np.where(usable[..., None], tangent / safe[..., None], 0.0)
    c = _tangential(tracks.c, unit)
    sigma: FloatArray = np.where(usable, np.sqrt(np.maximum(c + rate_psd * dt, 0.0)), 0.0)
    a = _tangential(tracks.a, unit)
    b = _tangential(tracks.b, unit)
    known = b > 1e-15
    lag: FloatArray = np.where(usable, np.where(known, a / np.where(known, b, 1.0), np.inf), 0.0)
    return rates, sigma, lag


class StackedBearingTracker(TrackerParams):
    """Kalman-filtered unit bearings, all landmarks in one array (see module docstring).

    Parameters and public attributes are those of
    :class:`companion.core.tracker.BearingTracker` (:class:`TrackerParams`).
    """

    def _init_state(self) -> None:
        self._index = {lid: i for i, lid in enumerate(self.landmark_ids)}
        self._alloc(3)

    def _alloc(self, d: int) -> None:
        self._d = d
        self._tracks = StackedTracks.empty((len(self.landmark_ids),), d)
        self._last_frame_s = -math.inf

    def update(self, frame: BearingFrame, received_s: float | None = None) -> None:
        """Feed one camera frame (capture stamp ``frame.stamp_s``, bearings NED), received
        at ``received_s``.

        As :meth:`companion.core.tracker.BearingTracker.update`.
        """
        t = frame.stamp_s
        self.last_accepted = 0
        if not math.isfinite(t) or t <= self._last_frame_s:
            return
        self._last_frame_s = t
        self._note_receipt(t, received_s)
        stacked_expire(self._tracks, t, self.hold_s)
        # Detections of mission landmarks; a repeated id is applied in a later pass, as
        # the per-landmark tracker applies it after the first.
        passes: list[dict[int, tuple[FloatArray, float]]] = [{}]
        for det in frame.detections:
            i = self._index.get(det.landmark_id)
            if i is None:
                continue
            z = np.asarray(det.bearing_ned, dtype=np.float64)
            if z.shape[0] != self._d:
                self._alloc(z.shape[0])
                self._last_frame_s = t
                passes = [{}]
            self._dim = z.shape[0]
            sigma = det.sigma_rad if det.sigma_rad is not None else self.noise_rad
            k = 0
            while i in passes[k]:
                k += 1
                if k == len(passes):
                    passes.append({})
            passes[k][i] = (z, sigma)
        accepted = 0
        for found in passes:
            if found:
                accepted += self._apply(found, t)
        self.last_accepted = accepted

    def _apply(self, found: dict[int, tuple[FloatArray, float]], t: float) -> int:
        """One detection for each landmark in ``found`` (:func:`stacked_apply`); the count used."""
        n, d = len(self.landmark_ids), self._d
        seen = np.zeros(n, dtype=bool)
        z = np.zeros((n, d))
        sigma = np.full(n, self.noise_rad)
        for i, (zi, si) in found.items():
            seen[i] = True
            z[i] = zi
            sigma[i] = si
        used, rejected = stacked_apply(self._tracks, z, seen, sigma, t, self.rate_psd,
                                       self.init_rate_std, self.confirm_frames, self._gate_for(d))
        self.gated_out += int(rejected)
        return int(used)

    def _usable(self, control_time_s: float) -> np.ndarray:
        return stacked_usable(self._tracks, control_time_s, self.usable_hold_s)

    def usable_ids(self, control_time_s: float) -> tuple[str, ...]:
        """Confirmed landmarks refreshed within ``hold_s + lag_s`` of ``control_time_s``,
        mission order."""
        return tuple(self.landmark_ids[i] for i in np.flatnonzero(self._usable(control_time_s)))

    def estimate(self, control_time_s: float) -> TrackedBearings:
        """Bearings of the usable landmarks predicted to ``control_time_s`` (s), unit rows.

        The filters are not changed. Rows follow the mission's landmark order.
        """
        # stacked_usable on floats (the same subtraction and comparison per track).
        tr = self._tracks
        hold = self.usable_hold_s
        rows = [i for i, (a, c, seen) in enumerate(zip(tr.active.tolist(), tr.confirmed.tolist(),
                                                         tr.last_seen.tolist(), strict=True))
                if a and c and control_time_s - seen <= hold]
        ids = tuple(self.landmark_ids[i] for i in rows)
        if not ids:  # empty rows, as BearingTracker's: this engine does estimate rates
            return TrackedBearings(stamp_s=control_time_s, landmark_ids=(),
                                   bearings_ned=np.zeros((0, self._dim)),
                                   rates_ned=np.zeros((0, self._dim)), rate_sigma=np.zeros(0),
                                   rate_lag_s=np.zeros(0))
        # One tracker's few rows: stacked_estimate and stacked_rates on floats, row by row
        # (tracker.predict_floats: the same operations, without numpy's per-call overhead).
        ul, wl, stamps = tr.u.tolist(), tr.w.tolist(), tr.stamp.tolist()
        al, bl, cl = tr.a.tolist(), tr.b.tolist(), tr.c.tolist()
        out = [predict_floats(ul[i], wl[i], (al[i], 0), (bl[i], 0), (cl[i], 0),
                              control_time_s - stamps[i], self.rate_psd) for i in rows]
        return TrackedBearings(stamp_s=control_time_s, landmark_ids=ids,
                               bearings_ned=np.array([o[0] for o in out]),
                               rates_ned=np.array([o[1] for o in out]),
                               rate_sigma=np.array([o[2] for o in out]),
                               rate_lag_s=np.array([o[3] for o in out]))

    def reset(self) -> None:
        """Forget every track (e.g. after a long camera outage)."""
        self._alloc(self._d)
        self.lag_s = 0.0
