"""Whether a start can be saved: some acceleration history within ``max_accel`` that keeps
every landmark inside the camera cone (issue 13's harsh bench).

Computed on the truth, once per start (position and velocity), independent of the
controller and of the noise: the world's vehicle (its acceleration lag, drag and ground,
without the autopilot's errors, wind or gusts) flies commands of norm at most the
mission's ``control.max_accel``, and the camera is the gimbal rule's as the lockstep
engines fly it: aimed at the mean bearing of all landmarks (the truth here; or, with
``aim="enclosing"``, the centre of their smallest enclosing cone, :mod:`companion.core.aim`),
re-aimed at every control tick and held between ticks. A history is a *witness* when the worst
landmark's angle from the axis stays at or below fov / 2 at every step of ``DT_S`` (half a
control tick) over the horizon, and it ends at rest (so holding still afterwards keeps the
cone for ever).

Every history begins as the companion's must: no bearing-only controller can act before
its tracker has confirmed the landmarks (``confirm_frames`` camera frames, plus the
camera's latency, rounded up to a control tick: 0.1 s at 30 Hz, 20 ms, 50 Hz), and until
then the autopilot flies the zero-velocity stop it was left with (its velocity loop,
gain 2/s, at the vehicle's own limit) and the gimbal stays where it was aimed at the start,
exactly as the lockstep engines do. So the label
answers "could a controller that sees what ours sees, when ours sees it, have kept the
cone", and a start is not called recoverable on the strength of a manoeuvre that had to
begin before the first bearing arrived. (The margin of the best history from t = 0, with
no acquisition, is reported too: ``margin_from_start_deg``.) Two searches, in order:

1. brake, then hold: the command -A w / |w| (A = ``max_accel``) until the velocity is
   small, then a velocity loop to rest (-``HOLD_GAIN_PER_S`` w, clamped): straight braking,
   the recovery an autopilot's own brake is;
2. if that fails, a small optimisation: piecewise-constant commands on ``SEGMENTS``
   intervals of ``SEGMENT_S`` (inside the ball of radius A), then the same brake and hold,
   chosen by the cross-entropy method (``POPULATION`` candidates, ``ITERATIONS`` rounds, the
   best ``ELITES`` refit a Gaussian) to maximise the worst margin over the horizon; all
   candidates fly at once as one batch of numpy arrays.

The camera is re-aimed at a control tick *after* it has seen that instant (a frame captured
at a tick was taken with the axis of the tick before, as in the engines), and before the
first re-aim it points at the truth mean bearing of the start, whatever the rule (the
engines' gimbal before any bearing).

A start is *recoverable* when either finds a witness. The search can miss a witness that
exists (a longer manoeuvre, one outside the family), so "not recoverable" means "no witness
found": a violation counted against a controller is always on a start that could have
been saved, and a start labelled unrecoverable may still be savable. The start is inside
the cone by construction (the bench's admissible starts), so a start at rest is always
recoverable by holding still.

**The camera as built** (:func:`replay_frames_out`, bench key ``recoverability_camera:
tracked``). The witness's camera above is aimed on the truth; the companion's is aimed on
its tracker's estimates, which lag and wander when the bearings turn fast (close to the
landmarks at speed: several rad/s) and can lose a landmark or confirm it late, and before
every landmark has been tracked once the gimbal is not re-aimed at all
(:class:`companion.core.homing.HomingLaw`). So a witness on the truth can fail for the
camera a real companion has, whatever the acceleration. The replay flies the witness's
history (:attr:`Recovery.plan`, then the brake and hold, started when the law first has a
field) in the lockstep engine with the episode's camera noise, dropout and seed, the
mission's tracker and the gimbal rule on the tracked bearings (:class:`WitnessReplay`); a
start recoverable on the truth is recoverable *for that episode* when no landmark leaves
the camera in any frame. Still one witness, so still "no witness found" when it fails: a
violation counted against a controller on such a label is on an episode where the same
camera, tracker and aim could have kept every landmark, with the same draws.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from companion.core.aim import Aim, enclosing_axis_batch
from companion.core.batchops import dot_last, min_last, norm_last, sum_rows
from companion.core.homing import HomingLaw, HomingParams, HomingStep
from companion.core.measurement import bearings_from
from companion.core.tracker import TrackerParams
from companion.core.types import FloatArray, TrackedBearings
from sim.lockstep.batch_vehicle import BatchVehicle, clamp_norm_batch, step_batch
from sim.lockstep.engine import EpisodeSpec, _perfect, run_episode
from sim.lockstep.laws import Law
from sim.lockstep.vehicle import VELOCITY_LOOP_GAIN_PER_S
from sim.lockstep.world import World, vehicle_model

DT_S = 0.01
HOLD_GAIN_PER_S = 2.0
SEGMENTS = 6
SEGMENT_S = 0.25
POPULATION = 96
ITERATIONS = 8
ELITES = 12
SETTLE_S = 2.0
"""Time after the braking should have stopped the vehicle for the lag and the hold to settle."""


@dataclass(frozen=True)
class Recovery:
    """The verdict on one start.

    Attributes
    ----------
    recoverable : bool
        A witness was found.
    method : str
        ``brake`` or ``search`` (the witness's family), or ``none``.
    margin_deg : float
        The best witness's worst margin (fov / 2 minus the worst landmark's angle from the
        axis over the horizon), degrees; negative when none was found (the best tried).
    margin_from_start_deg : float
        The same for brake-then-hold from t = 0, without the acquisition phase.
    """

    recoverable: bool
    method: str
    margin_deg: float
    margin_from_start_deg: float = math.nan
    plan: tuple[tuple[float, ...], ...] = ()
    """The witness's commands after the acquisition, one per ``SEGMENT_S`` segment, m/s^2
    (empty for ``brake``: braking and the hold follow at once)."""
    horizon_s: float = 0.0
    """How long the witness was flown, s (from t = 0)."""


def acquisition_s(world: World) -> float:
    """How long the companion is blind at the start: ``confirm_frames`` frames and the
    camera's latency, rounded up to the next control tick, s (module docstring)."""
    m = world.mission
    frames = TrackerParams(m.landmark_ids).confirm_frames
    blind = (frames - 1) / world.camera.rate_hz + world.camera.latency_ms / 1000.0
    rate = m.control.rate_hz
    return math.ceil(blind * rate - 1e-9) / rate


def _fly(world: World, start_m: FloatArray, v0_m_s: FloatArray, plans: FloatArray,
         max_accel: float, horizon_s: float, acquire_s: float = 0.0, aim: Aim = "mean"
         ) -> FloatArray:
    """Fly P candidate histories at once: the autopilot's stop for ``acquire_s``, then
    ``plans`` (P, S, d) commands for S * SEGMENT_S s (norm <= max_accel; S may be 0), then
    brake and hold. The worst margin (rad) of each over the horizon, (P,)."""
    p, segments, d = plans.shape
    vp, estimate = vehicle_model(_perfect(world), np.random.default_rng(0), velocity_noise_m_s=0.0)
    vehicle = BatchVehicle.build([vp] * p, [estimate] * p, [np.zeros(d)] * p, [0.0] * p, DT_S)
    limit = np.full(p, min(max_accel, vp.max_accel_m_s2))
    pos = np.repeat(start_m[None, :], p, axis=0).astype(np.float64)
    vel = np.repeat(v0_m_s[None, :], p, axis=0).astype(np.float64)
    acc = np.zeros((p, d))
    air = np.zeros((p, d))
    lms = np.broadcast_to(world.landmarks_m, (p, *world.landmarks_m.shape))
    half = 0.5 * math.radians(world.camera.fov_deg)
    worst = np.full(p, np.inf)
    braking = np.ones(p, dtype=bool)
    steps = math.ceil(horizon_s / DT_S)
    aim_every = max(1, round(1.0 / (world.mission.control.rate_hz * DT_S)))
    axis = np.zeros((p, d))
    for n in range(steps + 1):
        u = bearings_from(pos, lms)
        if n == 0:
            # The engines' camera at the start, before any bearing: the truth mean (the
            # gimbal held where it was), whatever the rule.
            s = sum_rows(u)
            axis = s / np.maximum(norm_last(s), 1e-12)[:, None]
        cos = np.minimum(1.0, np.maximum(-1.0, min_last(dot_last(u, axis[:, None, :]))))
        worst = np.minimum(worst, half - np.arccos(cos))
        if n == steps:
            break
        if n % aim_every == 0 and n * DT_S >= acquire_s - 1e-9:
            # Re-aimed at a control tick, after the camera has seen that instant: as in the
            # engines, a frame captured at a tick was taken with the axis of the tick before.
            if aim == "enclosing":
                axis = enclosing_axis_batch(u)[0]
            else:
                s = sum_rows(u)
                axis = s / np.maximum(norm_last(s), 1e-12)[:, None]
        t = n * DT_S
        seg = int((t - acquire_s) / SEGMENT_S + 1e-9) if t >= acquire_s - 1e-9 else -1
        if seg < 0:
            cmd = clamp_norm_batch(-VELOCITY_LOOP_GAIN_PER_S * vel, vehicle.max_accel_m_s2)
        elif seg < segments:
            cmd = plans[:, seg]
        else:
            speed = norm_last(vel)
            braking &= speed > 0.05 * max_accel
            brake = -(limit / np.maximum(speed, 1e-12))[:, None] * vel
            hold = clamp_norm_batch(-HOLD_GAIN_PER_S * vel, limit)
            cmd = np.where(braking[:, None], brake, hold)
        pos, vel, acc = step_batch(pos, vel, acc, cmd, DT_S, vehicle, air)
    return worst


def _ball(z: FloatArray, radius: float) -> FloatArray:
    """Unconstrained samples (..., d) mapped into the ball: z tanh(|z|) / |z| * radius."""
    n = np.maximum(norm_last(z), 1e-12)[..., None]
    out: FloatArray = z * (np.tanh(n) / n) * radius
    return out


def recovery(world: World, start_m: FloatArray, v0_m_s: FloatArray, max_accel: float,
             seed: int = 0, aim: Aim = "mean") -> Recovery:
    """The verdict on a start (module docstring); ``seed`` seeds the search; ``aim`` the
    gimbal rule the witness's camera follows (on the truth): ``mean`` (the shipped rule) or
    ``enclosing`` (:mod:`companion.core.aim`: never less room than the mean, so a start
    recoverable with ``mean`` is recoverable with ``enclosing``)."""
    start = np.asarray(start_m, dtype=np.float64)
    v0 = np.asarray(v0_m_s, dtype=np.float64)
    d = start.shape[0]
    speed = float(np.linalg.norm(v0))
    acquire = acquisition_s(world)
    from_start = math.degrees(float(_fly(world, start, v0, np.zeros((1, 0, d)), max_accel,
                                         speed / max_accel + SETTLE_S, aim=aim)[0]))
    brake = float(_fly(world, start, v0, np.zeros((1, 0, d)), max_accel,
                       acquire + speed / max_accel + SETTLE_S, acquire, aim=aim)[0])
    brake_horizon = acquire + speed / max_accel + SETTLE_S
    if brake >= 0.0:
        return Recovery(True, "brake", math.degrees(brake), from_start, (), brake_horizon)
    rng = np.random.default_rng(seed)
    plan_s = SEGMENTS * SEGMENT_S
    horizon = acquire + plan_s + (speed + max_accel * plan_s) / max_accel + SETTLE_S
    mean = np.zeros((SEGMENTS, d))
    if speed > 0.0:
        # Centre the first round on braking (a command just inside the ball along -v0).
        mean[:] = -v0 / speed * math.atanh(0.95)
    sigma = np.ones((SEGMENTS, d))
    best = brake
    for _ in range(ITERATIONS):
        z = mean + sigma * rng.normal(size=(POPULATION, SEGMENTS, d))
        plans = _ball(z, max_accel)
        worst = _fly(world, start, v0, plans, max_accel, horizon, acquire, aim)
        order = np.argsort(-worst)
        best = max(best, float(worst[order[0]]))
        if best >= 0.0:
            plan = tuple(tuple(float(x) for x in row) for row in plans[order[0]])
            return Recovery(True, "search", math.degrees(best), from_start, plan, horizon)
        elite = z[order[:ELITES]]
        mean = elite.mean(axis=0)
        sigma = elite.std(axis=0) + 0.05
    return Recovery(False, "none", math.degrees(best), from_start)


Job = tuple[World, FloatArray, FloatArray, float, int, Aim]
"""(world, start, start velocity, max_accel, seed, aim): one :func:`recovery` call."""


def _one(job: Job) -> Recovery:
    return recovery(*job)


def recovery_many(jobs: Sequence[Job], processes: int | None = None) -> list[Recovery]:
    """:func:`recovery` of every (world, start, start velocity, max_accel, seed, aim), in
    order, on ``processes`` worker processes (default: all cores)."""
    n = processes or os.cpu_count() or 1
    if n <= 1 or len(jobs) <= 1:
        return [_one(job) for job in jobs]
    with mp.get_context("fork").Pool(min(n, len(jobs))) as pool:
        return pool.map(_one, jobs, chunksize=4)


class _WitnessLaw:
    """Flies a witness's history through the companion's own camera pipeline: the
    mission's law (its tracker-fed gimbal aim, and when it first has a field) with its
    acceleration replaced by the witness's commands (:class:`WitnessReplay`)."""

    def __init__(self, params: HomingParams, plan: FloatArray, max_accel: float) -> None:
        self._law = HomingLaw(params)
        self._plan = plan
        self._limit = max_accel
        self._t0: float | None = None
        self._braking = True

    def step(self, tracked: TrackedBearings, velocity_m_s: FloatArray, *,
             gain_scale: float = 1.0) -> HomingStep:
        """The witness's command (``gain_scale`` changes nothing: the plan flies)."""
        hs = self._law.step(tracked, velocity_m_s)
        if self._t0 is None:
            if hs.accel_ned_m_s2 is None:
                return hs  # blind: the autopilot's stop, as the witness flies it
            self._t0 = tracked.stamp_s
        seg = int((tracked.stamp_s - self._t0) / SEGMENT_S + 1e-9)
        w = np.asarray(velocity_m_s, dtype=np.float64)
        if seg < self._plan.shape[0]:
            cmd = self._plan[seg]
        else:
            speed = float(np.linalg.norm(w))
            self._braking &= speed > 0.05 * self._limit
            if self._braking:
                cmd = -self._limit / max(speed, 1e-12) * w
            else:
                cmd = clamp_norm_batch((-HOLD_GAIN_PER_S * w)[None, :],
                                       np.array([self._limit]))[0]
        return replace(hs, accel_ned_m_s2=np.asarray(cmd, dtype=np.float64))


@dataclass(frozen=True)
class WitnessReplay:
    """A law factory (:data:`sim.lockstep.laws.LawFactory`) that replays a witness
    (:attr:`Recovery.plan`, then brake and hold) with the camera aimed by the mission's
    gimbal rule on the *tracked* bearings (``aim``), not the truth."""

    plan: tuple[tuple[float, ...], ...]
    max_accel: float
    aim: Aim = "mean"

    def __call__(self, params: HomingParams) -> Law:
        d = params.home_bearings.shape[1]
        plan = np.asarray(self.plan, dtype=np.float64).reshape(-1, d)
        return _WitnessLaw(replace(params, aim=self.aim), plan, self.max_accel)


def replay_frames_out(world: World, start_m: FloatArray, v0_m_s: FloatArray, rec: Recovery,
                      max_accel: float, aim: Aim, noise_deg: float, dropout: float, seed: int,
                      tracker_engine: Literal["mission", "filterpy", "stacked"] = "mission"
                      ) -> int:
    """Frames in which a landmark left the camera while the witness ``rec`` flew through the
    companion's camera pipeline (the lockstep engine's camera with ``noise_deg``,
    ``dropout`` and ``seed``, the tracker, the gimbal rule ``aim`` on the tracked bearings;
    the vehicle without the autopilot's errors, as the witness's): 0 when the witness also
    holds for a camera aimed as the companion aims it."""
    spec = EpisodeSpec(world=world, seed=seed, start_m=start_m, start_velocity_m_s=v0_m_s,
                       noise_deg=noise_deg, dropout=dropout, velocity_noise_m_s=0.0,
                       law=WitnessReplay(rec.plan, max_accel, aim), max_time_s=rec.horizon_s,
                       tracker_engine=tracker_engine, perfect_vehicle=True, setpoint="accel")
    return int(run_episode(spec).metrics["fov_violations"])


Replay = tuple[World, FloatArray, FloatArray, Recovery, float, Aim, float, float, int,
               Literal["mission", "filterpy", "stacked"]]
"""The arguments of one :func:`replay_frames_out` call."""


def _replay(job: Replay) -> int:
    return replay_frames_out(*job)


def replay_many(jobs: Sequence[Replay], processes: int | None = None) -> list[int]:
    """:func:`replay_frames_out` of every job, in order, on ``processes`` workers."""
    n = processes or os.cpu_count() or 1
    if n <= 1 or len(jobs) <= 1:
        return [_replay(job) for job in jobs]
    with mp.get_context("fork").Pool(min(n, len(jobs))) as pool:
        return pool.map(_replay, jobs, chunksize=4)
