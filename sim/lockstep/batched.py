"""Batched lockstep: N episodes advance together, one set of array operations per tick.

The loop of :func:`sim.lockstep.engine.run_episode` (the scalar reference), with
every quantity an array over a leading episode axis: the vehicle
(:mod:`sim.lockstep.batch_vehicle`), the camera with its gimbal, cone, noise,
dropouts, latency and false detections (:mod:`sim.camera.bearing_camera`'s
broadcasting :func:`~sim.camera.bearing_camera.detect`), the stacked tracker
(:func:`companion.core.stacked_tracker.stacked_apply` on (N, k, ...)), the
field, the law and the gimbal rule (:class:`companion.core.homing_batch.BatchHomingLaw`,
on :func:`companion.core.field.navigation_field_batch`), the arrival test
(:class:`companion.core.homing_batch.BatchArrivalMonitor`) and the metrics
(:class:`sim.lockstep.metrics.BatchRecorder`). The maths are the core's own
functions, which broadcast; nothing here is a second copy of the field or the law.

Episodes are grouped (:func:`batch_key`): one batch shares the control and camera
clocks and the latency (so ticks, captures and deliveries fall at the same
times), the landmark count k and dimension d, the vehicle model, the bearing
filter, the field options and the law (the field or one peer), and the arrival
test's smoothing and hold. Everything else (worlds, starts, noise, dropouts,
gains, margins, limits, seeds) varies per episode. An episode that ends leaves
the batch at once (its rows are dropped from every array), so finished episodes
cost nothing.

Randomness: each episode has its own streams (:class:`sim.lockstep.streams.EpisodeStreams`),
drawn ahead in blocks (:class:`BlockDraws`), so every episode uses exactly the numbers
the scalar engine draws for it. The two engines give the same metrics episode by
episode (``tests/unit/sim/lockstep/test_batched.py``); where they round differently
(a norm as a BLAS dot in the scalar vehicle, ``math`` against numpy transcendental
functions) the difference is in the last bits and has not changed a metric in any
episode tested.

Not batched: traces (``keep_trace``) and law factories without ``batch_law`` fly in
the scalar engine (:func:`run_batched` sends them there). Every tracker engine
setting runs the stacked formulation here (the same filter as filterpy's, equal to
rounding: ``tests/unit/core/test_stacked_tracker.py``).

Where the issue 13 safety filter goes: between the law's acceleration and the
setpoint (marked ``SAFETY FILTER`` in :func:`run_batch`), one more batched stage.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from companion.config import (
    correction_params,
    homing_params,
    inertial_params,
    safety_params,
    schedule_params,
)
from companion.core.arrival import inertial_tick_speed
from companion.core.arrival import tick_speed as tick_speed_of
from companion.core.batchops import all_last, norm_last
from companion.core.control import gimbal_axis, unicycle_from_field
from companion.core.field import pair_indices
from companion.core.gain_schedule import RangeGainSchedule
from companion.core.homing_batch import BatchArrivalMonitor, BatchHomingLaw, BatchHomingParams
from companion.core.inertial_velocity import InertialVelocity
from companion.core.measurement import bearings_from, cone_cos, in_cone
from companion.core.safety import SafetyFilter
from companion.core.stacked_tracker import (
    StackedTracks,
    stacked_apply,
    stacked_estimate,
    stacked_expire,
    stacked_rates,
    stacked_usable,
)
from companion.core.tracker import TrackerParams
from companion.core.types import FloatArray
from companion.core.velocity_correction import VelocityCorrection, correction_step
from sim.camera.bearing_camera import detect, false_detection
from sim.lockstep.batch_vehicle import (
    BatchVehicle,
    gust_step_batch,
    position_hold_accel_batch,
    step_batch,
    step_unicycle_batch,
    velocity_hold_accel_batch,
    walk_step_batch,
)
from sim.lockstep.engine import (
    FALSE_DECLARATION_GIVE_UP_S,
    PHYSICS_SUBSTEPS,
    STILL_SPEED_M_S,
    EpisodeResult,
    EpisodeSpec,
    _perfect,
    run_episode,
)
from sim.lockstep.laws import BatchLaw, resolve_law, safety_for
from sim.lockstep.metrics import BatchRecorder, Trace, fov_excess_deg, fov_margin_deg_batch
from sim.lockstep.streams import EpisodeStreams
from sim.lockstep.vehicle import (
    VELOCITY_LOOP_GAIN_PER_S,
    VehicleParams,
    VelocityEstimate,
)
from sim.lockstep.world import vehicle_model

BLOCK = 64
"""Events drawn ahead per stream and episode (a refill is one Generator call per episode)."""

MAX_BATCH = 4096
"""The most episodes :func:`run_batched` puts in one batch."""

Draw = Callable[[np.random.Generator, int], np.ndarray]


class BlockDraws:
    """One random stream per episode, drawn ahead in blocks, consumed one event per call.

    Every episode of the batch consumes an event at the same time (a tick, a substep, a
    frame), so one position serves all. Episodes without a stream (``None``: that
    purpose is off for them, and the scalar engine draws nothing) get zeros.

    Parameters
    ----------
    streams
        Per episode: (its Generator, how it draws ``block`` events), or None.
    shape
        One event's shape.
    dtype
        Of the draws.
    """

    def __init__(self, streams: list[tuple[np.random.Generator, Draw] | None],
                 shape: tuple[int, ...], dtype: type = np.float64) -> None:
        self._streams = streams
        self._buf: np.ndarray = np.zeros((len(streams), BLOCK, *shape), dtype=dtype)
        self._pos = BLOCK
        self.any = any(s is not None for s in streams)

    def next(self) -> np.ndarray:
        """The next event's draws, one row per episode."""
        if self._pos == BLOCK:
            for n, s in enumerate(self._streams):
                if s is not None:
                    self._buf[n] = s[1](s[0], BLOCK)
            self._pos = 0
        out: np.ndarray = self._buf[:, self._pos]
        self._pos += 1
        return out

    def take(self, rows: np.ndarray) -> None:
        """Keep the episodes ``rows``."""
        self._streams = [self._streams[n] for n in rows]
        self._buf = self._buf[rows]
        self.any = any(s is not None for s in self._streams)


def _normal(sigma: float, shape: tuple[int, ...]) -> Draw:
    return lambda g, b: g.normal(0.0, sigma, (b, *shape))


def _uniform(shape: tuple[int, ...]) -> Draw:
    return lambda g, b: g.random((b, *shape))


def _poisson(lam: float) -> Draw:
    return lambda g, b: g.poisson(lam, b)


def _vehicle_draws(rng: np.random.Generator, estimate: VelocityEstimate,
                   d: int) -> tuple[np.random.Generator, Draw] | None:
    """The vehicle-error stream's draws per control tick, as (3, d) standard normals: the
    report's noise (row 0, when there is noise), then the bias walk's draw of each physics
    substep (rows 1-2, when there is a walk), in the order the scalar engine draws them."""
    noise = estimate.noise_m_s > 0.0
    walk = estimate.params.walk_m_s > 0.0
    if not (noise or walk):
        return None
    rows = slice(0 if noise else 1, 3 if walk else 1)
    width = rows.stop - rows.start

    def draw(g: np.random.Generator, b: int) -> np.ndarray:
        out = np.zeros((b, 3, d))
        out[:, rows] = g.standard_normal((b, width, d))
        return out

    return rng, draw


def _batch_law(spec: EpisodeSpec) -> BatchLaw | None:
    factory = resolve_law(spec.law)
    make = getattr(factory, "batch_law", None)
    if make is None:
        return None
    mission = spec.world.mission
    law: BatchLaw = make(homing_params(mission))
    safety = (safety_for(spec.law, safety_params(mission))
              if spec.world.vehicle.model != "unicycle" else None)
    return replace(law, safety=safety) if safety is not None else law


def batch_key(spec: EpisodeSpec) -> tuple[Any, ...] | None:
    """What episodes of one batch share (module docstring); None: the scalar engine only."""
    if spec.keep_trace:
        return None
    law = _batch_law(spec)
    if law is None:
        return None
    w = spec.world
    m = w.mission
    return (w.dim, len(w.landmark_ids), m.control.rate_hz, w.camera.rate_hz, w.camera.latency_ms,
            w.vehicle.model, spec.bearing_filter, law.params.terminal, law.params.range_proxy,
            law.params.guard, law.name, m.arrival.smoothing, m.arrival.hold_s,
            m.arrival.still_now, m.arrival.every_tick, m.arrival.speed_sigmas,
            m.arrival.corrected_speed, law.safety,
            law.params.aim, schedule_params(m), correction_params(m), inertial_params(m).source,
            inertial_params(m).drag_per_s, inertial_params(m).lag_s)


@dataclass
class _Columns:
    """Per-episode arrays with a leading episode axis, compacted together."""

    data: dict[str, np.ndarray]

    def __getattr__(self, name: str) -> np.ndarray:
        try:
            out: np.ndarray = self.__dict__["data"][name]
            return out
        except KeyError as exc:
            raise AttributeError(name) from exc

    def set(self, name: str, value: np.ndarray) -> None:
        self.data[name] = value

    def take(self, rows: np.ndarray) -> None:
        self.data = {k: v[rows] for k, v in self.data.items()}


def run_batch(specs: Sequence[EpisodeSpec]) -> list[EpisodeResult]:
    """Fly episodes of one batch (the same :func:`batch_key`) together; results in input order.

    Raises
    ------
    ValueError
        The specs do not share one batch key (or one is not batchable).
    """
    if not specs:
        return []
    keys = {batch_key(s) for s in specs}
    if len(keys) != 1 or None in keys:
        raise ValueError(f"these episodes do not form one batch: {len(keys)} batch keys")
    n = len(specs)
    w0 = specs[0].world
    m0 = w0.mission
    d = w0.dim
    k = len(w0.landmark_ids)
    unicycle = w0.vehicle.model == "unicycle"
    hold_filter = specs[0].bearing_filter == "hold"
    dt_ctrl = 1.0 / m0.control.rate_hz
    dt_phys = dt_ctrl / PHYSICS_SUBSTEPS
    dt_cam = 1.0 / w0.camera.rate_hz
    latency_s = w0.camera.latency_ms / 1000.0

    laws = [_batch_law(s) for s in specs]
    cols: dict[str, list[Any]] = {name: [] for name in (
        "landmarks", "home", "start", "v0", "fov", "cos_half", "noise_rad", "dropout",
        "false_rate", "trk_sigma", "trk_hold", "max_time", "radius", "axis", "k_v", "k_w",
        "vmode", "index")}
    vparams: list[VehicleParams] = []
    estimates: list[VelocityEstimate] = []
    winds: list[FloatArray] = []
    gust_sigma: list[float] = []
    streams: list[EpisodeStreams] = []
    for idx, spec in enumerate(specs):
        world = spec.world
        mission = world.mission
        cam = world.camera
        noise_deg = cam.noise_deg if spec.noise_deg is None else spec.noise_deg
        fov_rad = math.radians(cam.fov_deg)
        tracker_noise = mission.tracker.noise_deg
        if spec.noise_deg is not None and spec.match_tracker_noise:
            tracker_noise = max(tracker_noise, spec.noise_deg)
        start = world.start_m if spec.start_m is None else np.asarray(spec.start_m, float)
        v0 = (world.start_velocity_m_s if spec.start_velocity_m_s is None
              else np.asarray(spec.start_velocity_m_s, float))
        axis = gimbal_axis(bearings_from(start, world.landmarks_m))
        cols["landmarks"].append(world.landmarks_m)
        cols["home"].append(world.home_m)
        cols["start"].append(start)
        cols["v0"].append(np.zeros(d) if unicycle else v0)
        cols["fov"].append(fov_rad)
        cols["cos_half"].append(cone_cos(fov_rad))
        cols["noise_rad"].append(math.radians(noise_deg))
        cols["dropout"].append(cam.dropout if spec.dropout is None else spec.dropout)
        cols["false_rate"].append(cam.false_rate)
        cols["trk_sigma"].append(math.radians(tracker_noise))
        cols["trk_hold"].append(mission.tracker.hold_s)
        cols["max_time"].append(world.file.max_time_s if spec.max_time_s is None else spec.max_time_s)
        cols["radius"].append(world.file.arrival_radius_m)
        cols["axis"].append(axis if axis is not None else np.eye(d)[-1])
        cols["k_v"].append(mission.control.k_v)
        cols["k_w"].append(mission.control.k_w)
        cols["vmode"].append((mission.mavlink.setpoint if spec.setpoint == "mission"
                              else spec.setpoint) == "velocity")
        cols["index"].append(idx)
        es = EpisodeStreams.from_seed(spec.seed)
        streams.append(es)
        # The scalar engine's vehicle, built the same way (its first draws are the bias and
        # offset directions); its stream then goes on in the blocks below.
        vp, estimate = vehicle_model(_perfect(world) if spec.perfect_vehicle else world,
                                     es.vehicle, velocity_noise_m_s=spec.velocity_noise_m_s)
        vparams.append(vp)
        estimates.append(estimate)
        winds.append(world.wind_m_s)
        gust_sigma.append(world.vehicle.gust)
    ep = _Columns({name: np.array(vals) for name, vals in cols.items()})
    vehicle = BatchVehicle.build(vparams, estimates, winds, gust_sigma, dt_s=dt_phys)
    params = [bl.params for bl in laws if bl is not None]
    law_params = BatchHomingParams(
        home_bearings=np.array([p.home_bearings for p in params]),
        eps=np.array([p.eps for p in params]),
        guard_margin=np.array([p.guard_margin for p in params]),
        tangential_gain=np.array([p.tangential_gain for p in params]),
        accel_gain=np.array([p.gains.accel_gain for p in params]),
        damping_per_s=np.array([p.gains.damping_per_s for p in params]),
        max_accel_m_s2=np.array([p.gains.max_accel_m_s2 for p in params]),
        max_speed_m_s=np.array([p.gains.max_speed_m_s for p in params]),
        max_angle_rad=np.array([p.arrival.max_angle_rad for p in params]),
        max_delta=np.array([p.arrival.max_delta for p in params]),
        arrival_max_speed_m_s=np.array([p.arrival.max_speed_m_s for p in params]),
        integral_time_s=np.array([p.integral.time_s if p.integral.enabled else 0.0
                                  for p in params]),
        integral_cap=np.array([p.integral.max_accel_m_s2 * p.integral.time_s / p.gains.accel_gain
                               for p in params]),
        integral_zone=np.array([p.integral.zone for p in params]),
        terminal=params[0].terminal, range_proxy=params[0].range_proxy, aim=params[0].aim,
        guard=params[0].guard,
    )
    homing = BatchHomingLaw(law_params, laws[0].direction if laws[0] is not None else None)
    safety_settings = laws[0].safety if laws[0] is not None else None
    safety = (SafetyFilter(safety_settings, w0.landmark_ids, d, ep.fov, law_params.max_accel_m_s2,
                           shape=(n,)) if safety_settings is not None else None)
    gp = schedule_params(m0)
    schedule = (RangeGainSchedule(gp, w0.landmark_ids, d, shape=(n,))
                if gp.enabled and not unicycle else None)
    # The reported velocity's error from the bearings, on the schedule's range estimates
    # (its own schedule's when the gains do not follow the range), as the scalar engine.
    cp = correction_params(m0)
    correction = VelocityCorrection(cp, d, shape=(n,)) if cp.enabled and not unicycle else None
    ranges = (None if correction is None else schedule if schedule is not None
              else RangeGainSchedule(replace(gp, mode="range"), w0.landmark_ids, d, shape=(n,)))
    # The velocity from the bearings and the commanded acceleration (core.inertial_velocity),
    # on the acceleration-setpoint rows, on the same range estimates as the scalar engine.
    ip = inertial_params(m0)
    inertial = (InertialVelocity(ip, law_params.home_bearings, shape=(n,),
                                 sigma_rad=ep.trk_sigma.copy())
                if ip.enabled and not unicycle else None)
    iranges = (None if inertial is None else schedule if schedule is not None
               else RangeGainSchedule(replace(gp, mode="range"), w0.landmark_ids, d, shape=(n,)))
    hold_s = params[0].arrival.hold_s
    monitor = BatchArrivalMonitor(hold_s, m0.arrival.smoothing, n, d, len(pair_indices(k)[0]),
                                  max_ticks=math.ceil(hold_s / dt_ctrl) + 3,
                                  still_now=m0.arrival.still_now,
                                  every_tick=m0.arrival.every_tick)
    rec = BatchRecorder(ep.home, ep.radius)
    trk = TrackerParams(w0.landmark_ids)
    gate = trk._gate_for(d)  # the filter's own gate rule
    tracks = StackedTracks.empty((n, k), d)
    held_u = np.zeros((n, k, d))
    held_stamp = np.full((n, k), -math.inf)

    errors = BlockDraws([_vehicle_draws(s.vehicle, e, d) for s, e in zip(streams, estimates,
                                                                         strict=True)], (3, d))
    gusts = BlockDraws([(s.gust, lambda g, b: g.normal(size=(b, d))) if sig > 0.0 else None
                        for s, sig in zip(streams, vehicle.gust_m_s, strict=True)], (d,))
    drops = BlockDraws([(s.camera.dropout, _uniform((k,))) if p > 0.0 else None
                        for s, p in zip(streams, ep.dropout, strict=True)], (k,))
    noises = BlockDraws([(s.camera.noise, _normal(float(sig), (k, d))) if sig > 0.0 else None
                         for s, sig in zip(streams, ep.noise_rad, strict=True)], (k, d))
    falses = BlockDraws([(s.camera.false_count, _poisson(float(r))) if r > 0.0 else None
                         for s, r in zip(streams, ep.false_rate, strict=True)], (), np.int64)
    false_gens = [s.camera.false_draw for s in streams]

    st = _Columns({
        "pos": ep.start.astype(np.float64), "vel": ep.v0.astype(np.float64),
        "acc": np.zeros((n, d)), "heading": np.zeros(n), "gust": np.zeros((n, d)),
        "walk": np.zeros((n, d)), "vref": np.zeros((n, d)), "vref_on": np.zeros(n, dtype=bool),
        "axis": ep.axis.copy(), "declared": np.zeros(n, dtype=bool),
        "still": np.full(n, np.nan), "psi_prev": np.full(n, np.nan),
        "hold_point": np.full((n, d), np.nan),
    })
    velocity_mode = bool(ep.vmode.any())
    vref_dt = min(max(dt_ctrl, 0.0), 0.2)  # as VelocityReference.advance limits the step
    pending: deque[list[Any]] = deque()
    results: list[EpisodeResult | None] = [None] * n
    t = 0.0
    n_tick = 0
    next_capture = 0.0

    def drop(done: np.ndarray) -> None:
        """Record the episodes ``done`` (bool over the batch) and remove them everywhere."""
        nonlocal tracks, vehicle, false_gens, held_u, held_stamp
        for idx, metrics in zip(ep.index[done], rec.finish_rows(done), strict=True):
            results[int(idx)] = EpisodeResult(metrics=metrics, trace=Trace(), sim_time_s=t)
        rows = np.flatnonzero(~done)
        for obj in (ep, st, rec, homing, monitor, errors, gusts, drops, noises, falses):
            obj.take(rows)
        if safety is not None:
            safety.take(rows)
        if schedule is not None:
            schedule.take(rows)
        if correction is not None and ranges is not None:
            correction.take(rows)
            if ranges is not schedule:
                ranges.take(rows)
        if inertial is not None and iranges is not None:
            inertial.take(rows)
            if iranges is not schedule:
                iranges.take(rows)
        tracks = tracks.take(rows)
        vehicle = vehicle.take(rows)
        false_gens = [false_gens[r] for r in rows]
        held_u, held_stamp = held_u[rows], held_stamp[rows]
        for frame in pending:
            frame[1], frame[2] = frame[1][rows], frame[2][rows]

    def capture() -> tuple[FloatArray, np.ndarray]:
        """One camera frame of every episode: the metrics' FOV terms, then the detections."""
        truth = bearings_from(st.pos, ep.landmarks)
        inside = in_cone(truth, st.axis, ep.fov, cos_half=ep.cos_half)
        rec.frame(fov_margin_deg_batch(truth, ep.fov), ~all_last(inside),
                  fov_excess_deg(truth, st.axis, ep.fov))
        z, keep = detect(truth, inside, ep.dropout, drops.next() if drops.any else None,
                         noises.next() if noises.any else None)
        if noises.any:
            z = np.where((ep.noise_rad > 0.0)[:, None, None], z, truth)
        if falses.any:
            counts = falses.next()
            for row in np.flatnonzero(counts):
                draws = false_gens[row].random(3 * int(counts[row])).reshape(-1, 3)
                for one in draws:
                    index, bearing = false_detection(st.axis[row], ep.fov[row], one, k)
                    z[row, int(index)] = bearing
                    keep[row, int(index)] = True
        return z, keep

    while len(ep.index):
        over = t > ep.max_time
        if over.any():
            drop(over)
            if not len(ep.index):
                break
        # 1. Frames whose latency has elapsed reach the bearing source.
        while pending and pending[0][0] <= t + 1e-9:
            _, z, seen, stamp = pending.popleft()
            if hold_filter:
                held_u = np.where(seen[..., None], z, held_u)
                held_stamp = np.where(seen, stamp, held_stamp)
            else:
                stacked_expire(tracks, stamp, ep.trk_hold)
                stacked_apply(tracks, z, seen, np.broadcast_to(ep.trk_sigma[:, None], seen.shape),
                              stamp, trk.rate_psd, trk.init_rate_std, trk.confirm_frames, gate)
        if hold_filter:
            usable = t - held_stamp <= ep.trk_hold[:, None]
            u = np.where(usable[..., None], held_u, 0.0)
        else:
            usable = stacked_usable(tracks, t, ep.trk_hold)
            u = stacked_estimate(tracks, t, usable)
        # 2. The homing law on the bearings and the reported velocity.
        # The autopilot's estimate (truth + bias + walk) and its report (+ white noise).
        draws = errors.next() if errors.any else None
        estimate_v = st.vel + (vehicle.bias_m_s + st.walk)
        vel_report = estimate_v
        if draws is not None:
            noisy = vehicle.velocity_noise_m_s > 0.0
            vel_report = np.where(noisy[:, None], estimate_v
                                  + vehicle.velocity_noise_m_s[:, None] * draws[:, 0], estimate_v)
        declared = st.declared
        # Velocity setpoints: the law runs on the companion's own velocity reference, which
        # starts from the report when homing starts (VelocityReference).
        law_velocity = vel_report
        if velocity_mode:
            use = ep.vmode & ~declared
            start = use & ~st.vref_on
            if start.any():
                st.set("vref", np.where(start[:, None], vel_report, st.vref))
                st.set("vref_on", st.vref_on | start)
            law_velocity = np.where(use[:, None], st.vref, vel_report)
        rates = rate_sigma = rate_lag = None
        if (safety is not None or schedule is not None or correction is not None
                or inertial is not None):
            # The tracker's rates, for the safety filter and the gain schedule.
            if hold_filter:
                rates = np.zeros_like(u)
                rate_sigma = np.full(usable.shape, np.inf)
                rate_lag = np.full(usable.shape, np.inf)
            else:
                rates, rate_sigma, rate_lag = stacked_rates(tracks, t, usable, trk.rate_psd)
        scale = None
        if schedule is not None:
            # The gain schedule, every tick, on the vehicle's motion: the reported velocity, or
            # the inertial filter's where it runs settled (as the scalar engine).
            assert rates is not None and rate_sigma is not None and rate_lag is not None
            sched_v = (inertial.schedule_velocity(vel_report) if inertial is not None
                       else vel_report)
            scale = schedule.step(t, u, rates, rate_sigma, rate_lag, usable, sched_v)
        n_hat = None
        if correction is not None and ranges is not None:
            assert rates is not None and rate_sigma is not None and rate_lag is not None
            if ranges is not schedule:
                ranges.step(t, u, rates, rate_sigma, rate_lag, usable, vel_report)
            n_hat = correction_step(correction, ranges, t, u, rates, rate_sigma, usable)
            # Acceleration setpoints: the law damps on the corrected velocity.
            law_velocity = np.where(ep.vmode[:, None], law_velocity, law_velocity - n_hat)
        v_in = None
        if inertial is not None and iranges is not None:
            assert rates is not None and rate_sigma is not None and rate_lag is not None
            if iranges is not schedule:
                iranges.step(t, u, rates, rate_sigma, rate_lag, usable, vel_report)
            v_in = inertial.step(t, u, usable, iranges.rho, iranges.var, vel_report)
            # Acceleration setpoints: the law damps on the filter's velocity, and the gains
            # follow the range corrected by its k.
            law_velocity = np.where(ep.vmode[:, None], law_velocity, v_in)
            if scale is not None:
                scale = np.where(ep.vmode, scale, inertial.gain_scale(
                    scale, iranges.rho, usable, gp.reference_range_m, gp.min_scale))
        hs = homing.step(t, u, usable, law_velocity, scale)
        hp = homing.params
        arrival_velocity = (vel_report - n_hat if n_hat is not None
                            and m0.arrival.corrected_speed else vel_report)
        tick_speed = None
        if inertial is not None:
            arrival_velocity = np.where(ep.vmode[:, None], arrival_velocity,
                                        inertial.arrival_velocity(vel_report))
            # Every tick's speed: the inertial velocity's, or not still where it fell back
            # (the velocity-setpoint rows as the scalar engine without the filter).
            tick_speed = np.where(ep.vmode, tick_speed_of(arrival_velocity)
                                  if m0.arrival.every_tick else 0.0,
                                  inertial_tick_speed(
                                      arrival_velocity, inertial.on,
                                      inertial.velocity_sigma()
                                      if m0.arrival.speed_sigmas > 0.0 else 0.0,
                                      m0.arrival.speed_sigmas))
        newly = ~declared & monitor.update(t, hs, arrival_velocity, hp.max_angle_rad,
                                           hp.max_delta, hp.arrival_max_speed_m_s, tick_speed)
        if newly.any():
            declared = declared | newly
            st.set("declared", declared)
            rec.declare(t, st.pos, st.vel, newly)
        st.set("axis", np.where(hs.aim_defined[:, None], hs.aim_ned, st.axis))
        # 3. The setpoint, or a zero-velocity stop (no field, or arrival declared).
        cmd = hs.accel_ned_m_s2
        has_field = hs.has_field
        fb = hs.field
        sent = ~declared & has_field
        if safety is not None:
            # The safety filter (companion.core.safety) between the law and the setpoint, on
            # the tracker's bearings and rates and the reported velocity, every tick.
            assert rates is not None and rate_sigma is not None and rate_lag is not None
            sb = safety.step(t, u, rates, rate_sigma, rate_lag, usable, vel_report, cmd, sent)
            cmd = sb.accel_ned_m_s2
            rec.safety(sb.active)
        if inertial is not None:
            inertial.command(cmd, sent & ~ep.vmode)  # flown until the next tick
        flown = None
        if velocity_mode:
            flown = ep.vmode & sent
            st.set("vref_on", st.vref_on & ~(ep.vmode & ~sent))
            st.set("vref", np.where(flown[:, None], st.vref + cmd * vref_dt, st.vref))
        rec.sample(t, st.pos, st.vel, cmd, sent)
        arrival = rec.arrival_time_s
        arrived = ~np.isnan(arrival)
        done = arrived & declared
        false_decl = declared & ~arrived
        if false_decl.any():
            speed = norm_last(st.vel)
            still = np.where(speed < STILL_SPEED_M_S, np.where(np.isnan(st.still), t, st.still),
                             np.nan)
            still = np.where(false_decl, still, st.still)
            st.set("still", still)
            done |= false_decl & (t - still > FALSE_DECLARATION_GIVE_UP_S)
        if done.any():
            drop(done)
            if not len(ep.index):
                break
            keep = ~done
            cmd, sent, has_field, declared = cmd[keep], sent[keep], has_field[keep], st.declared
            if draws is not None:
                draws = draws[keep]
            if flown is not None:
                flown = flown[keep]
            if n_hat is not None:
                n_hat = n_hat[keep]
            if unicycle:
                fb_f, fb_v, fb_v_star, fb_delta = (fb.f[keep], fb.v[keep], fb.v_star[keep],
                                                   fb.delta_min[keep])
        elif unicycle:
            fb_f, fb_v, fb_v_star, fb_delta = fb.f, fb.v, fb.v_star, fb.delta_min
        # 4. The vehicle in sub-steps, and the camera frames that fall in them.
        if unicycle:
            uc_speed, uc_omega, psi = unicycle_from_field(
                fb_f, fb_v, fb_v_star, fb_delta, st.heading, st.psi_prev, dt_ctrl, ep.k_v, ep.k_w)
            st.set("psi_prev", np.where(has_field, psi, st.psi_prev))
            go = has_field & ~declared
            uc_speed = np.where(go, uc_speed, 0.0)
            uc_omega = np.where(go, uc_omega, 0.0)
        for sub in range(PHYSICS_SUBSTEPS):
            if unicycle:
                pos, vel, heading = step_unicycle_batch(st.pos, st.heading, uc_speed, uc_omega,
                                                        dt_phys)
                st.set("heading", heading)
            else:
                # The stop setpoint is flown by the autopilot's velocity loop, on its estimate;
                # after the hand-over the autopilot's Hold holds where the declaration was.
                v_est = st.vel + (vehicle.bias_m_s + st.walk)
                hold = velocity_hold_accel_batch(v_est, vehicle.max_accel_m_s2)
                handed: np.ndarray = st.declared
                new_hold = handed & np.isnan(st.hold_point[:, 0])
                if new_hold.any():
                    st.set("hold_point", np.where(new_hold[:, None], st.pos, st.hold_point))
                if handed.any():
                    hold = np.where(handed[:, None], position_hold_accel_batch(
                        np.where(handed[:, None], st.hold_point, st.pos), st.pos, v_est,
                        vehicle.max_accel_m_s2), hold)
                flying = cmd
                if flown is not None:
                    sent_ref = st.vref if n_hat is None else st.vref + n_hat
                    flying = np.where(flown[:, None],
                                      VELOCITY_LOOP_GAIN_PER_S * (sent_ref - v_est) + cmd, cmd)
                accel = np.where(sent[:, None], flying, hold)
                if gusts.any:
                    st.set("gust", gust_step_batch(st.gust, vehicle, gusts.next()))
                pos, vel, acc = step_batch(st.pos, st.vel, st.acc, accel, dt_phys, vehicle,
                                           vehicle.wind_m_s + st.gust)
                st.set("acc", acc)
            st.set("pos", pos)
            st.set("vel", vel)
            if draws is not None:
                st.set("walk", walk_step_batch(st.walk, vehicle, draws[:, 1 + sub]))
            n_tick += 1
            t = n_tick * dt_phys
            if t + 1e-9 >= next_capture:
                next_capture += dt_cam
                pending.append([t + latency_s, *capture(), t])
    return [r for r in results if r is not None]


def run_batched(specs: Sequence[EpisodeSpec], max_batch: int = MAX_BATCH) -> list[EpisodeResult]:
    """Every spec, batched where it can be (:func:`batch_key`), in input order.

    Specs that cannot be batched fly in the scalar engine.
    """
    groups: dict[tuple[Any, ...], list[int]] = {}
    out: list[EpisodeResult | None] = [None] * len(specs)
    for n, spec in enumerate(specs):
        key = batch_key(spec)
        if key is None:
            out[n] = run_episode(spec)
        else:
            groups.setdefault(key, []).append(n)
    for members in groups.values():
        for lo in range(0, len(members), max_batch):
            part = members[lo:lo + max_batch]
            for n, result in zip(part, run_batch([specs[i] for i in part]), strict=True):
                out[n] = result
    return [r for r in out if r is not None]
