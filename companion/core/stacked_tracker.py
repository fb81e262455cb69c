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
same estimates within 1e-9). ``filterpy`` stays the mission default (it is the
reference implementation, issue 4); ``stacked`` is what lockstep benchmarks use
when they ask for speed (``bench/speed.py`` measures both).

One behaviour differs, on a path no camera takes: a detection whose dimension
(2 or 3) differs from the tracks' restarts every track in the new dimension,
where the per-landmark tracker restarts only that landmark's.

Time is data: frame stamps and control times are passed in, never read here.
"""

from __future__ import annotations

import math

import numpy as np

from companion.core.tracker import RADIAL_FLOOR, TrackerParams
from companion.core.types import BearingFrame, FloatArray, TrackedBearings


class StackedBearingTracker(TrackerParams):
    """Kalman-filtered unit bearings, all landmarks in one array (see module docstring).

    Parameters and public attributes are those of
    :class:`companion.core.tracker.BearingTracker` (:class:`TrackerParams`).
    """

    def _init_state(self) -> None:
        self._index = {lid: i for i, lid in enumerate(self.landmark_ids)}
        self._alloc(3)

    def _alloc(self, d: int) -> None:
        n = len(self.landmark_ids)
        self._d = d
        # State x = [u, u_dot] as two (n, d) arrays; P = [[A, B], [B^T, C]] as three (n, d, d).
        self._u = np.zeros((n, d))
        self._w = np.zeros((n, d))
        self._a = np.zeros((n, d, d))
        self._b = np.zeros((n, d, d))
        self._c = np.zeros((n, d, d))
        self._stamp = np.zeros(n)
        self._last_seen = np.full(n, -math.inf)
        self._hits = np.zeros(n, dtype=np.int64)
        self._confirmed = np.zeros(n, dtype=bool)
        self._active = np.zeros(n, dtype=bool)
        self._last_frame_s = -math.inf
        self._eye_d = np.eye(d)

    def _noise(self, u: FloatArray, sigma: FloatArray) -> FloatArray:
        """R for each row of ``u`` (m, d), each with its sigma (m,): shape (m, d, d)."""
        n = np.sqrt((u * u).sum(axis=1))
        unit = u / np.where(n > 1e-12, n, 1.0)[:, None]
        outer = unit[:, :, None] * unit[:, None, :]
        s2 = (sigma * sigma)[:, None, None]
        r: FloatArray = s2 * (self._eye_d + (RADIAL_FLOOR - 1.0) * outer)
        return r

    def update(self, frame: BearingFrame) -> None:
        """Feed one camera frame (capture stamp ``frame.stamp_s``, bearings NED).

        As :meth:`companion.core.tracker.BearingTracker.update`.
        """
        t = frame.stamp_s
        self.last_accepted = 0
        if not math.isfinite(t) or t <= self._last_frame_s:
            return
        self._last_frame_s = t
        self._active &= ~(t - self._last_seen > self.hold_s)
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
        """One detection for each landmark in ``found``: start, or predict-gate-update.

        Every step runs on all n rows at once (a handful of landmarks: an operation costs
        the same for 4 rows as for 1); masks pick which rows take the result.
        Returns the number of measurements used.
        """
        n, d = len(self.landmark_ids), self._d
        seen = np.zeros(n, dtype=bool)
        z = np.zeros((n, d))
        sigma = np.full(n, self.noise_rad)
        for i, (zi, si) in found.items():
            seen[i] = True
            z[i] = zi
            sigma[i] = si
        old = seen & self._active
        fresh = seen & ~self._active
        # Predict rows in ``old`` to t: F = [[I, dt I], [0, I]] on the blocks, plus Q(dt).
        dt = np.where(old, np.round(t - self._stamp, 9), 0.0)  # as tracker.transition rounds
        q = self.rate_psd
        dt1 = dt[:, None, None]
        a, b, c, eye = self._a, self._b, self._c, self._eye_d
        bt = np.swapaxes(b, 1, 2)
        a = a + dt1 * (b + bt) + (dt1 * dt1) * c + (q / 3.0) * (dt1 * dt1 * dt1) * eye
        b = b + dt1 * c + (q / 2.0) * (dt1 * dt1) * eye
        c = c + (q * dt1) * eye
        u = self._u + dt[:, None] * self._w
        w = self._w
        # Gate on y^T S^-1 y with S = A + R (H = [I, 0]).
        r = self._noise(u, sigma)
        y = z - u
        s_inv = np.linalg.inv(a + r)
        s_inv_y = (s_inv @ y[:, :, None])[:, :, 0]
        m2 = (y * s_inv_y).sum(axis=1)
        ok = old & (m2 <= self._gate_for(self._d))
        rejected = old & ~ok
        self.gated_out += int(rejected.sum())
        # The Kalman update on the blocks: K = P H^T S^-1 = [A S^-1; B^T S^-1], x + K y,
        # P - K S K^T (= filterpy's Joseph form (I - K H) P (I - K H)^T + K R K^T for this,
        # the optimal, gain): A - K_top A, B - K_top B, C - K_bot B; A and C re-symmetrised.
        bt = np.swapaxes(b, 1, 2)
        k_top = a @ s_inv
        k_bot = bt @ s_inv
        u_new = u + (a @ s_inv_y[:, :, None])[:, :, 0]
        w_new = w + (bt @ s_inv_y[:, :, None])[:, :, 0]
        a_new = a - k_top @ a
        a_new = 0.5 * (a_new + np.swapaxes(a_new, 1, 2))
        b_new = b - k_top @ b
        c_new = c - k_bot @ b
        c_new = 0.5 * (c_new + np.swapaxes(c_new, 1, 2))
        # Commit: updated where the gate passed, predicted where it failed, restarted where
        # new (or where a tentative track's measurement failed the gate).
        restart = fresh | (rejected & ~self._confirmed)
        keep_pred = rejected & ~restart
        if ok.all():
            self._u, self._w, self._a, self._b, self._c = u_new, w_new, a_new, b_new, c_new
        else:
            for dst, upd in ((self._u, u_new), (self._w, w_new)):
                np.copyto(dst, upd, where=ok[:, None])
            for dst3, upd3 in ((self._a, a_new), (self._b, b_new), (self._c, c_new)):
                np.copyto(dst3, upd3, where=ok[:, None, None])
        if keep_pred.any():
            self._u[keep_pred], self._a[keep_pred] = u[keep_pred], a[keep_pred]
            self._b[keep_pred], self._c[keep_pred] = b[keep_pred], c[keep_pred]
        if restart.any():
            self._u[restart] = z[restart]
            self._w[restart] = 0.0
            self._a[restart] = self._noise(z[restart], sigma[restart])
            self._b[restart] = 0.0
            self._c[restart] = self.init_rate_std**2 * eye
        self._stamp[seen] = t
        self._last_seen[ok | restart] = t
        self._hits[ok] += 1
        self._hits[restart] = 1
        self._confirmed[ok] |= self._hits[ok] >= self.confirm_frames
        self._confirmed[restart] = self.confirm_frames <= 1
        self._active |= restart
        return int(ok.sum() + fresh.sum())

    def _usable(self, control_time_s: float) -> np.ndarray:
        return self._active & self._confirmed & (control_time_s - self._last_seen <= self.hold_s)

    def usable_ids(self, control_time_s: float) -> tuple[str, ...]:
        """Confirmed landmarks refreshed within ``hold_s`` of ``control_time_s``, mission order."""
        return tuple(self.landmark_ids[i] for i in np.flatnonzero(self._usable(control_time_s)))

    def estimate(self, control_time_s: float) -> TrackedBearings:
        """Bearings of the usable landmarks predicted to ``control_time_s`` (s), unit rows.

        The filters are not changed. Rows follow the mission's landmark order.
        """
        rows = np.flatnonzero(self._usable(control_time_s))
        ids = tuple(self.landmark_ids[i] for i in rows)
        if not ids:
            return TrackedBearings(stamp_s=control_time_s, landmark_ids=(),
                                   bearings_ned=np.zeros((0, self._dim)))
        u = self._u[rows] + (control_time_s - self._stamp[rows])[:, None] * self._w[rows]
        u /= np.sqrt(np.einsum("ij,ij->i", u, u))[:, None]
        return TrackedBearings(stamp_s=control_time_s, landmark_ids=ids, bearings_ned=u)

    def reset(self) -> None:
        """Forget every track (e.g. after a long camera outage)."""
        self._alloc(self._d)
