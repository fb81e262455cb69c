"""Per-landmark bearing filter: noise, false detections, dropouts and latency.

Model (one Kalman filter per landmark, run with filterpy's ``predict`` and
``update`` functions; bearing dimension d in {2, 3}):

- state x = [u, u_dot] (2d): the bearing vector and its rate (1/s); constant
  rate, F(dt) = [[I, dt I], [0, I]], with process noise of a white bearing
  acceleration of spectral density ``rate_psd`` (1/s^3):
  Q(dt) = rate_psd [[dt^3/3 I, dt^2/2 I], [dt^2/2 I, dt I]].
- measurement z = h(x) + w = u + w, H = [I, 0]; the bearing ``u`` itself is
  h of :func:`companion.core.measurement.bearings_from` (eq. (bearingdef)),
  the function the camera simulator uses, and w the camera's angular noise
  with covariance R = :func:`companion.core.measurement.angular_noise_cov`
  (sigma^2 P(u), on the tangent plane) at the predicted bearing, plus a
  radial floor (``RADIAL_FLOOR``) sigma^2 u u^T so that R is not singular.
- gating: a measurement is used only if its squared Mahalanobis distance
  y^T S^-1 y (y = z - H x, S = H P H^T + R) is below ``gate_chi2`` (default the
  chi-square 99.9 % point for d degrees of freedom); a rejected one counts in
  :attr:`BearingTracker.gated_out` and as a miss. A tentative track whose
  second measurement fails the gate restarts from it (a false detection seeded
  it).
- life cycle: a landmark's first detection starts a tentative track; it is
  confirmed after ``confirm_frames`` accepted measurements; a track with no
  accepted measurement for longer than ``hold_s`` is dropped.
- output: each usable (confirmed, not stale) track's bearing predicted to the
  control time (latency compensation: the frame stamps are capture times),
  renormalised to unit norm.

Two engines run this one filter (mission ``tracker.engine``):
:class:`BearingTracker` here (``filterpy``: a filterpy step per landmark, the reference
implementation; filterpy, and SciPy with it, is imported only when one is built) and
:class:`companion.core.stacked_tracker.StackedBearingTracker` (``stacked``, the default: all
landmarks in one batch of numpy operations, equal to rounding);
:func:`companion.core.tracking.tracker_from_config` builds the mission's.

Time is data: frame stamps and control times are passed in, never read here.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from companion.core.types import BearingFrame, FloatArray, TrackedBearings

CHI2_999 = {2: 13.816, 3: 16.266}
"""Chi-square 99.9 % points for 2 and 3 degrees of freedom (the default gates)."""

RADIAL_FLOOR = 1e-2
"""Radial measurement variance as a fraction of sigma^2 (conditioning only)."""

COINCIDENT_COS = 1.0 - 1e-12
"""Home bearings with a cosine above this are the same direction (as in companion.config)."""


@dataclass(slots=True)
class _Track:
    x: FloatArray  # state [u, u_dot], shape (2d,)
    P: FloatArray  # state covariance, (2d, 2d)
    dim_z: int  # d
    stamp_s: float  # time of the filter's state (last predict/update), s
    last_seen_s: float  # stamp of the last accepted measurement, s
    hits: int
    confirmed: bool


def transition(dt_s: float, d: int) -> FloatArray:
    """F(dt) of the constant-rate model, shape (2d, 2d) (read-only, cached)."""
    return _transition(round(dt_s, 9), d)


@lru_cache(maxsize=256)
def _transition(dt_s: float, d: int) -> FloatArray:
    f = np.eye(2 * d)
    f[:d, d:] = dt_s * np.eye(d)
    f.setflags(write=False)
    return f


def process_noise(dt_s: float, d: int, rate_psd: float) -> FloatArray:
    """Q(dt) of a white bearing acceleration of spectral density ``rate_psd`` (1/s^3).

    Camera frames come at a steady rate, so the few distinct dt values are cached
    (the arrays are read-only).
    """
    return _process_noise(round(dt_s, 9), d, rate_psd)


@lru_cache(maxsize=256)
def _process_noise(dt_s: float, d: int, rate_psd: float) -> FloatArray:
    eye = np.eye(d)
    q: FloatArray = rate_psd * np.block(
        [[dt_s**3 / 3.0 * eye, dt_s**2 / 2.0 * eye], [dt_s**2 / 2.0 * eye, dt_s * eye]]
    )
    q.setflags(write=False)
    return q


def measurement_noise(u: FloatArray, sigma_rad: float) -> FloatArray:
    """R at unit bearing ``u``: the camera's angular noise cov plus the radial floor."""
    n = math.sqrt(float(u @ u))
    unit = u / n if n > 1e-12 else u
    # angular_noise_cov(unit, sigma) + RADIAL_FLOOR sigma^2 u u^T, with u u^T formed once.
    outer = np.outer(unit, unit)
    r: FloatArray = (sigma_rad**2) * (_eye(unit.shape[0]) - outer) + (
        RADIAL_FLOOR * sigma_rad**2) * outer
    return r


@lru_cache(maxsize=4)
def _eye(d: int) -> FloatArray:
    e = np.eye(d)
    e.setflags(write=False)
    return e


def mahalanobis2(y: FloatArray, s: FloatArray) -> float:
    """y^T S^-1 y for a symmetric positive definite S; closed form for d = 2, 3."""
    d = y.shape[0]
    if d == 3:
        (a, b, c), (_, e, f), (_, _, i) = s.tolist()
        y0, y1, y2 = y.tolist()
        # Adjugate of the symmetric [[a, b, c], [b, e, f], [c, f, i]].
        m00, m01, m02 = e * i - f * f, c * f - b * i, b * f - c * e
        m11, m12, m22 = a * i - c * c, b * c - a * f, a * e - b * b
        det = a * m00 + b * m01 + c * m02
        if det > 0.0:
            q = (m00 * y0 * y0 + m11 * y1 * y1 + m22 * y2 * y2
                 + 2.0 * (m01 * y0 * y1 + m02 * y0 * y2 + m12 * y1 * y2))
            return float(q / det)
    elif d == 2:
        (a, b), (_, e) = s.tolist()
        y0, y1 = y.tolist()
        det = a * e - b * b
        if det > 0.0:
            return float((e * y0 * y0 - 2.0 * b * y0 * y1 + a * y1 * y1) / det)
    return float(y @ np.linalg.solve(s, y))


@lru_cache(maxsize=4)
def _observation(d: int) -> FloatArray:
    """H = [I, 0], shape (d, 2d) (read-only, cached)."""
    h = np.hstack([np.eye(d), np.zeros((d, d))])
    h.setflags(write=False)
    return h


class TrackerParams:
    """The settings and counters both engines share (their ``__init__``); build the
    mission's engine with :func:`companion.core.tracking.tracker_from_config`.

    Parameters
    ----------
    landmark_ids
        The mission's ids; detections with any other id are ignored.
    noise_deg
        Expected camera noise, 1 sigma per axis, degrees (mission ``tracker.noise_deg``),
        used when a detection carries no ``sigma_rad``.
    hold_s
        A landmark with no accepted measurement for longer than this is dropped, s
        (mission ``tracker.hold_s``). The hold counts from when the newest frame was
        received when the caller says so (``update(frame, received_s)``: see
        :attr:`lag_s`), else from its capture stamp.
    confirm_frames
        Accepted measurements before a new track is used.
    rate_psd
        Spectral density of the bearing acceleration, 1/s^3.
    init_rate_std
        1-sigma of a new track's bearing rate, 1/s.
    gate_chi2
        Gate on the squared Mahalanobis distance; None: ``CHI2_999[d]``.
    """

    def __init__(
        self,
        landmark_ids: Sequence[str],
        noise_deg: float = 0.5,
        hold_s: float = 0.3,
        *,
        confirm_frames: int = 3,
        rate_psd: float = 0.005,
        init_rate_std: float = 0.5,
        gate_chi2: float | None = None,
    ) -> None:
        self.landmark_ids = tuple(landmark_ids)
        self.noise_rad = math.radians(noise_deg)
        self.hold_s = float(hold_s)
        self.confirm_frames = int(confirm_frames)
        self.rate_psd = float(rate_psd)
        self.init_rate_std = float(init_rate_std)
        self.gate_chi2 = gate_chi2
        self.gated_out = 0
        """Measurements rejected by the gate so far."""
        self.last_accepted = 0
        """Measurements of the last ``update`` that were used (gate passed or new track)."""
        self._dim = 3  # bearing dimension of the last detection seen (for empty outputs)
        self._last_frame_s = -math.inf
        self.lag_s = 0.0
        """How late the newest frame arrived (received minus captured, s, >= 0; 0 when the
        caller gives no receipt time). A landmark stays usable while the control time is
        within ``hold_s + lag_s`` of its last measurement's capture: the hold covers camera
        misses, and a camera chain's latency does not eat it (with a detector 0.15-0.3 s
        behind its frames on a loaded computer, the capture-stamped hold dropped every
        landmark at once between two frames: PX4 SITL, rendered frames, docs/results.md)."""
        self._init_state()

    def _note_receipt(self, stamp_s: float, received_s: float | None) -> None:
        """A frame captured at ``stamp_s`` was used, received at ``received_s`` (None:
        unknown, the hold counts from the capture)."""
        self.lag_s = 0.0 if received_s is None else max(0.0, float(received_s) - stamp_s)

    @property
    def usable_hold_s(self) -> float:
        """The hold at the control time: ``hold_s + lag_s``, s."""
        return self.hold_s + self.lag_s

    def _init_state(self) -> None:
        """Set up the engine's own state (called last by ``__init__``)."""

    def _gate_for(self, d: int) -> float:
        return self.gate_chi2 if self.gate_chi2 is not None else CHI2_999.get(d, 16.266)


@lru_cache(maxsize=1)
def filterpy_kalman() -> tuple[Callable[..., Any], Callable[..., Any]]:
    """filterpy's ``predict`` and ``update``, imported on the first :class:`BearingTracker`:
    filterpy imports SciPy (seconds of start-up on a small computer), which the stacked
    engine and the rest of the companion do not need."""
    from filterpy.kalman import predict, update  # noqa: PLC0415

    return predict, update


class BearingTracker(TrackerParams):
    """Kalman-filtered unit bearings to the mission's landmarks (see module docstring).

    One filterpy step per landmark (``tracker.engine: filterpy``); parameters as
    :class:`TrackerParams`. filterpy is imported when the first one is built.
    """

    def _init_state(self) -> None:
        self._known = frozenset(self.landmark_ids)
        self._tracks: dict[str, _Track] = {}
        self._kf_predict, self._kf_update = filterpy_kalman()

    def _new_track(self, z: FloatArray, stamp_s: float, sigma_rad: float) -> _Track:
        d = z.shape[0]
        x = np.concatenate([z, np.zeros(d)])
        P = np.block(
            [
                [measurement_noise(z, sigma_rad), np.zeros((d, d))],
                [np.zeros((d, d)), self.init_rate_std**2 * np.eye(d)],
            ]
        )
        return _Track(
            x=x, P=P, dim_z=d, stamp_s=stamp_s, last_seen_s=stamp_s, hits=1,
            confirmed=self.confirm_frames <= 1,
        )

    def update(self, frame: BearingFrame, received_s: float | None = None) -> None:
        """Feed one camera frame (capture stamp ``frame.stamp_s``, bearings NED), received
        at ``received_s`` (s, the stamps' clock; None: unknown, see :attr:`lag_s`).

        Frames older than the newest frame already used are ignored whole.
        Tracks not refreshed for longer than ``hold_s`` before this frame are
        dropped first. :attr:`last_accepted` counts the measurements used.
        """
        t = frame.stamp_s
        self.last_accepted = 0
        if not math.isfinite(t) or t <= self._last_frame_s:
            return
        self._last_frame_s = t
        self._note_receipt(t, received_s)
        for lid in [k for k, tr in self._tracks.items() if t - tr.last_seen_s > self.hold_s]:
            del self._tracks[lid]
        accepted = 0
        for det in frame.detections:
            if det.landmark_id not in self._known:
                continue
            z = np.asarray(det.bearing_ned, dtype=np.float64)
            self._dim = z.shape[0]
            sigma = det.sigma_rad if det.sigma_rad is not None else self.noise_rad
            track = self._tracks.get(det.landmark_id)
            if track is None or track.dim_z != z.shape[0]:
                self._tracks[det.landmark_id] = self._new_track(z, t, sigma)
                accepted += 1
                continue
            if self._step(track, z, t, sigma):
                accepted += 1
            elif not track.confirmed:
                self._tracks[det.landmark_id] = self._new_track(z, t, sigma)
        self.last_accepted = accepted

    def _step(self, track: _Track, z: FloatArray, t: float, sigma_rad: float) -> bool:
        """Predict ``track`` to ``t``, gate ``z`` and update; True if it was accepted."""
        d = z.shape[0]
        dt = t - track.stamp_s
        x, P = self._kf_predict(track.x, track.P, transition(dt, d),
                                process_noise(dt, d, self.rate_psd))
        track.x, track.P = x, P
        track.stamp_s = t
        R = measurement_noise(x[:d], sigma_rad)
        # H = [I, 0]: the innovation and its covariance S = H P H^T + R are slices.
        y = z - x[:d]
        s = P[:d, :d] + R
        if mahalanobis2(y, s) > self._gate_for(d):
            self.gated_out += 1
            return False
        track.x, track.P = self._kf_update(x, P, z, R, _observation(d))
        track.last_seen_s = t
        track.hits += 1
        track.confirmed = track.confirmed or track.hits >= self.confirm_frames
        return True

    def usable_ids(self, control_time_s: float) -> tuple[str, ...]:
        """Confirmed landmarks refreshed within ``hold_s + lag_s`` of ``control_time_s``,
        mission order."""
        out = []
        hold = self.usable_hold_s
        for lid in self.landmark_ids:
            tr = self._tracks.get(lid)
            if tr is not None and tr.confirmed and control_time_s - tr.last_seen_s <= hold:
                out.append(lid)
        return tuple(out)

    def estimate(self, control_time_s: float) -> TrackedBearings:
        """Bearings of the usable landmarks predicted to ``control_time_s`` (s), unit rows.

        The filters are not changed (the prediction is F(dt) x, not a filter step).
        Rows follow the mission's landmark order.
        """
        ids = self.usable_ids(control_time_s)
        rows: list[list[float]] = []
        rates: list[list[float]] = []
        sigmas: list[float] = []
        lags: list[float] = []
        for lid in ids:
            tr = self._tracks[lid]
            d = tr.dim_z
            x = tr.x.tolist()
            p = tr.P.tolist()
            top, bottom = p[:d], p[d:]
            unit, rate, sigma, lag = predict_floats(x[:d], x[d:], (top, 0), (top, d),
                                                    (bottom, d), control_time_s - tr.stamp_s,
                                                    self.rate_psd)
            rows.append(unit)
            rates.append(rate)
            sigmas.append(sigma)
            lags.append(lag)
        bearings = np.array(rows) if rows else np.zeros((0, self._dim))
        return TrackedBearings(stamp_s=control_time_s, landmark_ids=ids, bearings_ned=bearings,
                               rates_ned=np.array(rates) if rates else np.zeros((0, self._dim)),
                               rate_sigma=np.array(sigmas), rate_lag_s=np.array(lags))

    def reset(self) -> None:
        """Forget every track (e.g. after a long camera outage)."""
        self._tracks.clear()
        self._last_frame_s = -math.inf
        self.lag_s = 0.0


Block = tuple[list[list[float]], int]
"""A d x d block of a covariance as (its d rows, the column it starts at)."""


def predict_floats(u: list[float], w: list[float], a: Block, b: Block, c: Block, dt: float,
                   rate_psd: float) -> tuple[list[float], list[float], float, float]:
    """One track's output ``dt`` after its state [u, w], P = [[A, B], [B^T, C]], on floats
    (no numpy call per landmark; both engines' ``estimate``): the unit bearing
    u_hat = u_p / |u_p|, u_p = u + dt w; its rate P(u_hat) w / |u_p|; the rate sigma
    sqrt(tan(C) + rate_psd dt) and the lag tan(A) / tan(B) (inf while tan(B) <= 1e-15),
    tan(m) = (tr m - u_hat^T m u_hat) / (d - 1) the mean of a block over the plane
    orthogonal to u_hat. The operations of
    :func:`companion.core.stacked_tracker.stacked_estimate` and ``stacked_rates`` in their
    order (bitwise the same values)."""
    d = len(u)
    if d == 2:
        x0, x1 = u
        w0, w1 = w
        x2 = w2 = 0.0
    else:
        x0, x1, x2 = u
        w0, w1, w2 = w
    u0, u1, u2 = x0 + dt * w0, x1 + dt * w1, x2 + dt * w2
    n = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    e0, e1, e2 = u0 / n, u1 / n, u2 / n
    along = e0 * w0 + e1 * w1 + e2 * w2
    unit = [e0, e1] if d == 2 else [e0, e1, e2]
    rate = [(w0 - e0 * along) / n, (w1 - e1 * along) / n]
    if d == 3:
        rate.append((w2 - e2 * along) / n)
    sigma = math.sqrt(max(_tangential_floats(c, e0, e1, e2, d) + rate_psd * dt, 0.0))
    b_t = _tangential_floats(b, e0, e1, e2, d)
    lag = _tangential_floats(a, e0, e1, e2, d) / b_t if b_t > 1e-15 else math.inf
    return unit, rate, sigma, lag


def _tangential_floats(block: Block, e0: float, e1: float, e2: float, d: int) -> float:
    """(tr m - e^T m e) / (d - 1) of a d x d block m, e the unit bearing."""
    rows, c = block
    ra, rb = rows[0], rows[1]
    if d == 2:
        m00, m01, m10, m11 = ra[c], ra[c + 1], rb[c], rb[c + 1]
        return (m00 + m11) - (e0 * (m00 * e0 + m01 * e1) + e1 * (m10 * e0 + m11 * e1))
    rc = rows[2]
    m00, m01, m02 = ra[c], ra[c + 1], ra[c + 2]
    m10, m11, m12 = rb[c], rb[c + 1], rb[c + 2]
    m20, m21, m22 = rc[c], rc[c + 1], rc[c + 2]
    quad = (e0 * (m00 * e0 + m01 * e1 + m02 * e2) + e1 * (m10 * e0 + m11 * e1 + m12 * e2)
            + e2 * (m20 * e0 + m21 * e1 + m22 * e2))
    return ((m00 + m11 + m22) - quad) / 2.0


def home_bearings_for(
    tracked: TrackedBearings, landmark_ids: Sequence[str], home_bearings: FloatArray
) -> FloatArray:
    """Rows of the mission's u_i* (``home_bearings``, rows in ``landmark_ids`` order) for
    the landmarks in ``tracked``, in its order: the ``u_star`` to pair with its bearings."""
    index = {lid: i for i, lid in enumerate(landmark_ids)}
    rows = [index[lid] for lid in tracked.landmark_ids]
    out: FloatArray = np.asarray(home_bearings, dtype=np.float64)[rows]
    return out


def field_ready(
    tracked: TrackedBearings, landmark_ids: Sequence[str], home_bearings: FloatArray
) -> bool:
    """True when >= 2 tracked landmarks have distinct home bearings (the field can run)."""
    if len(tracked.landmark_ids) < 2:
        return False
    u_star = home_bearings_for(tracked, landmark_ids, home_bearings)
    cos = u_star @ u_star.T
    return bool(np.any(cos[~np.eye(len(u_star), dtype=bool)] <= COINCIDENT_COS))
