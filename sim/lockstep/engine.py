"""Lockstep simulation: the companion's own core and the sim models, simulated time.

One process, no sockets, no clock: as fast as the CPU allows. Per control
tick (``control.rate_hz``) the loop

1. delivers camera frames whose latency has elapsed to the bearing source
   (the tracker, or the hold-last ablation),
2. runs the homing law (:class:`companion.core.homing.HomingLaw`, the same
   object ``homing fly`` runs) on the bearings and the *reported* velocity,
3. applies the supervisor's two outcomes that matter physically: the
   acceleration setpoint, or a zero-velocity stop (no field, or arrival
   declared), which the autopilot's velocity loop turns into braking,
4. advances the vehicle (``sim.lockstep.vehicle.step``) in sub-steps, capturing
   camera frames at ``camera.rate_hz``. The camera axis follows the gimbal
   rule (the mean of the bearings the companion tracks, so held through
   camera misses) as the companion commands it each tick; the gimbal is
   ideal here (the mock autopilot's gimbal model adds slew limits).

The episode ends when the truth has arrived and the companion has declared
arrival, when a declared vehicle sits still away from home (a false
declaration will not fix itself), or at ``max_time_s`` (so "declared within
the time limit" is measured, not cut short).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, Literal, Protocol

import msgspec
import numpy as np

from companion.config import (
    correction_params,
    homing_params,
    inertial_params,
    safety_params,
    schedule_params,
)
from companion.core.arrival import ArrivalMonitor, inertial_tick_speed
from companion.core.bearing_hold import HeldBearings
from companion.core.control import VelocityReference, gimbal_axis, unicycle_from_field
from companion.core.gain_schedule import RangeGainSchedule
from companion.core.homing import HomingStep
from companion.core.inertial_velocity import TrackedInertial
from companion.core.measurement import in_cone
from companion.core.safety import SafetyFilter
from companion.core.types import BearingFrame, FloatArray, TrackedBearings
from companion.core.velocity_correction import TrackedCorrection
from sim.camera.bearing_camera import Camera, CameraParams
from sim.lockstep.laws import LawFactory, resolve_law, safety_for
from sim.lockstep.metrics import EpisodeRecorder, Trace, fov_excess_deg, fov_margin_deg
from sim.lockstep.streams import EpisodeStreams
from sim.lockstep.vehicle import (
    VehicleState,
    gust_step,
    position_hold_accel,
    step,
    step_unicycle,
    velocity_hold_accel,
    velocity_loop_accel,
)
from sim.lockstep.world import World, vehicle_model

PHYSICS_SUBSTEPS = 2
STILL_SPEED_M_S = 0.05
FALSE_DECLARATION_GIVE_UP_S = 3.0


class Capture(Protocol):
    """A camera replacing the bearing camera (``EpisodeSpec.camera``)."""

    def __call__(self, t_s: float, state: VehicleState, axis_ned: FloatArray,
                 truth: FloatArray) -> BearingFrame: ...


CaptureFactory = Callable[[World, np.random.Generator], Capture]


class BearingSource(Protocol):
    """What the loop needs from a tracker: frames in, bearings at a time out."""

    def update(self, frame: BearingFrame) -> None: ...

    def estimate(self, t_s: float) -> TrackedBearings: ...


@dataclass(frozen=True)
class EpisodeSpec:
    """One lockstep episode: a world plus what a test or a benchmark varies.

    Attributes
    ----------
    world
        The world (truth, camera, vehicle, mission).
    seed
        Seed of the episode's random streams (:mod:`sim.lockstep.streams`: one per
        purpose, so the batched engine draws the same numbers).
    start_m, start_velocity_m_s
        Override the world's start.
    noise_deg, dropout, velocity_noise_m_s
        Override camera noise, dropout and reported-velocity noise.
    law
        Which controller flies: a :data:`sim.lockstep.laws.FIELD_PRESETS` name, or a
        factory (:class:`sim.lockstep.laws.TunedField`, the peers of :mod:`sim.bench.peers`).
    bearing_filter
        ``tracker`` (the companion's Kalman tracker) or ``hold`` (ablation).
    keep_trace
        Keep time series for plots.
    tracker_engine
        ``mission`` (the mission's ``tracker.engine``), ``filterpy`` or ``stacked``: the
        same filter, two implementations (equal to rounding).
    match_tracker_noise
        With ``noise_deg`` set, the tracker expects max(noise_deg, the mission's
        ``tracker.noise_deg``), as a companion configured for that camera would.
    perfect_vehicle
        Switch off the world's velocity-estimate bias and accel scale/offset (the maths
        without the autopilot's errors).
    setpoint
        ``mission`` (the mission's ``mavlink.setpoint``), ``accel`` or ``velocity``: what the
        companion sends, and so which autopilot loop flies it (module docstring).
    camera
        ``(world, rng) -> capture``: replaces the bearing camera; ``capture(t, state, axis,
        truth)`` returns the frame captured at t (:mod:`sim.camera.pixel_loop` renders
        and detects). None: the bearing camera.
    """

    world: World
    seed: int = 0
    start_m: FloatArray | None = None
    start_velocity_m_s: FloatArray | None = None
    noise_deg: float | None = None
    dropout: float | None = None
    velocity_noise_m_s: float | None = None
    law: str | LawFactory = "mission"
    bearing_filter: Literal["tracker", "hold"] = "tracker"
    keep_trace: bool = False
    max_time_s: float | None = None
    match_tracker_noise: bool = True
    tracker_engine: Literal["mission", "filterpy", "stacked"] = "mission"
    perfect_vehicle: bool = False
    setpoint: Literal["mission", "accel", "velocity"] = "mission"
    camera: CaptureFactory | None = None


def _perfect(world: World) -> World:
    """``world`` with the autopilot's estimation and actuation errors off (velocity bias,
    its walk, accel scale and offset); noise, drag and lag stay as the world sets them."""
    vehicle = msgspec.structs.replace(world.vehicle, velocity_bias_m_s=0.0,
                                      velocity_bias_walk_m_s=0.0, accel_scale=1.0,
                                      accel_offset_m_s2=0.0)
    return replace(world, file=msgspec.structs.replace(world.file, vehicle=vehicle))


@dataclass
class EpisodeResult:
    """Metrics (docs/interfaces.md) and, if kept, the trace for a plot."""

    metrics: dict[str, Any]
    trace: Trace
    sim_time_s: float


def tracker_noise_deg(spec: EpisodeSpec) -> float:
    """The bearing noise the companion's tracker expects, deg: the mission's, or with
    ``noise_deg`` set and ``match_tracker_noise`` the larger of the two (a companion is
    configured for its camera: when an experiment changes the camera noise, the tracker
    expects that noise, never below the mission's value)."""
    noise = spec.world.mission.tracker.noise_deg
    if spec.noise_deg is not None and spec.match_tracker_noise:
        noise = max(noise, spec.noise_deg)
    return noise


def make_bearing_source(spec: EpisodeSpec) -> BearingSource:
    """The tracker the mission configures, or the hold-last ablation."""
    m = spec.world.mission
    if spec.bearing_filter == "hold":
        return HeldBearings(m.landmark_ids, m.tracker.hold_s)
    from companion.core.tracking import make_tracker  # noqa: PLC0415 (imports filterpy)

    noise = tracker_noise_deg(spec)
    engine = m.tracker.engine if spec.tracker_engine == "mission" else spec.tracker_engine
    return make_tracker(m.landmark_ids, noise, m.tracker.hold_s, engine)


def run_episode(spec: EpisodeSpec) -> EpisodeResult:
    """Fly one episode in lockstep and return its metrics."""
    world = spec.world
    mission = world.mission
    streams = EpisodeStreams.from_seed(spec.seed)
    cam_cfg = world.camera
    noise_deg = cam_cfg.noise_deg if spec.noise_deg is None else spec.noise_deg
    cam = Camera(
        CameraParams(
            fov_rad=math.radians(cam_cfg.fov_deg),
            rate_hz=cam_cfg.rate_hz,
            noise_rad=math.radians(noise_deg),
            dropout=cam_cfg.dropout if spec.dropout is None else spec.dropout,
            latency_s=cam_cfg.latency_ms / 1000.0,
            false_rate=cam_cfg.false_rate,
        ),
        world.landmark_ids,
        world.landmarks_m,
        streams.camera,
    )
    veh = world.vehicle
    # The vehicle's errors draw from their own stream, so that switching them off
    # (``perfect_vehicle``) leaves the camera's draws as they are.
    vparams, estimate = vehicle_model(
        _perfect(world) if spec.perfect_vehicle else world, streams.vehicle,
        velocity_noise_m_s=spec.velocity_noise_m_s)
    params = homing_params(mission)
    law = resolve_law(spec.law)(params)
    settings = safety_for(spec.law, safety_params(mission)) if veh.model != "unicycle" else None
    safety = (SafetyFilter(settings, mission.landmark_ids, world.dim, params.fov_rad,
                           params.gains.max_accel_m_s2) if settings is not None else None)
    gp = schedule_params(mission)
    schedule = (RangeGainSchedule(gp, mission.landmark_ids, world.dim)
                if gp.enabled and veh.model != "unicycle" else None)
    # The reported velocity's error from the bearings (core.velocity_correction), on the
    # schedule's range estimates (its own when the gains do not follow the range).
    cp = correction_params(mission)
    correction = (TrackedCorrection(cp, mission.landmark_ids, world.dim, schedule, gp)
                  if cp.enabled and veh.model != "unicycle" else None)
    source = make_bearing_source(spec)
    monitor = ArrivalMonitor(params.arrival, mission.arrival.smoothing)
    velocity_mode = (mission.mavlink.setpoint if spec.setpoint == "mission"
                     else spec.setpoint) == "velocity"
    # The velocity from the bearings and the commanded acceleration (core.inertial_velocity),
    # acceleration setpoints only, on the schedule's range estimates as the correction.
    ip = inertial_params(mission)
    inertial = (TrackedInertial(ip, mission.landmark_ids, mission.home_bearings, schedule, gp,
                                math.radians(tracker_noise_deg(spec)))
                if ip.enabled and not unicycle_model(world) and not velocity_mode else None)
    vref = VelocityReference()
    rec = EpisodeRecorder(world.home_m, world.file.arrival_radius_m, keep_trace=spec.keep_trace)
    # A camera that replaces the bearing camera draws from its noise stream.
    capture = spec.camera(world, streams.camera.noise) if spec.camera is not None else None

    start = world.start_m if spec.start_m is None else np.asarray(spec.start_m, float)
    v0 = world.start_velocity_m_s if spec.start_velocity_m_s is None else spec.start_velocity_m_s
    state = VehicleState.at_rest(start, v0)
    unicycle = veh.model == "unicycle"
    if unicycle:
        state = replace(state, velocity_m_s=np.zeros(2))
    axis = gimbal_axis(cam.truth(start))
    axis = axis if axis is not None else np.eye(world.dim)[-1]
    wind = world.wind_m_s
    gust = np.zeros(world.dim)
    dt_ctrl = 1.0 / mission.control.rate_hz
    dt_phys = dt_ctrl / PHYSICS_SUBSTEPS
    dt_cam = 1.0 / cam.params.rate_hz
    max_time = world.file.max_time_s if spec.max_time_s is None else spec.max_time_s
    pending: deque[tuple[float, BearingFrame]] = deque()
    next_capture = 0.0
    psi_prev: float | None = None
    declared = False
    hold_point: FloatArray | None = None
    still_since: float | None = None
    t = 0.0
    n_tick = 0
    while t <= max_time:
        while pending and pending[0][0] <= t + 1e-9:
            source.update(pending.popleft()[1])
        tracked = source.estimate(t)
        vel_report = estimate.report(state.velocity_m_s)
        homing = not declared
        # The gain schedule (every tick, on the vehicle's motion: the reported velocity, or the
        # inertial filter's where it runs settled).
        sched_v = inertial.schedule_velocity(vel_report) if inertial is not None else vel_report
        scale = schedule.step_tracked(tracked, sched_v) if schedule is not None else None
        n_hat = correction.step(tracked, vel_report) if correction is not None else None
        v_in = inertial.step(tracked, vel_report) if inertial is not None else None
        law_velocity = vref.start(vel_report) if velocity_mode and homing else vel_report
        if n_hat is not None and not velocity_mode:
            law_velocity = law_velocity - n_hat  # damp on the corrected velocity
        if v_in is not None:
            law_velocity = v_in  # damp on the bearings' and commands' velocity
            if scale is not None and inertial is not None:
                scale = inertial.gain_scale(scale, tracked)  # the range corrected by k
        # A law without a schedule is called as before (a caller's own law need not take
        # gain_scale).
        if scale is not None:
            hs = law.step(tracked, law_velocity, gain_scale=scale)
        else:
            hs = law.step(tracked, law_velocity)
        arrival_velocity = (inertial.arrival_velocity(vel_report) if inertial is not None
                            else vel_report - n_hat
                            if n_hat is not None and mission.arrival.corrected_speed
                            else vel_report)
        # Every tick's speed: the inertial velocity's, or not still where it fell back.
        sigmas = mission.arrival.speed_sigmas
        tick_speed = (float(inertial_tick_speed(
            arrival_velocity, inertial.filter.on,
            inertial.filter.velocity_sigma() if sigmas > 0.0 else 0.0, sigmas))
            if inertial is not None else None)
        if not declared and monitor.update(t, hs, arrival_velocity, tick_speed):
            declared = True
            rec.declare(t, state.position_m, state.velocity_m_s)
        if hs.gimbal_axis_ned is not None:
            axis = hs.gimbal_axis_ned
        stopping = declared or hs.accel_ned_m_s2 is None
        cmd = None if stopping else hs.accel_ned_m_s2
        if safety is not None:
            # The safety filter between the law and the setpoint (every tick: its range
            # estimates follow the motion while there is no command too).
            ss = safety.step_tracked(tracked, vel_report, cmd)
            cmd = ss.accel_ned_m_s2
            rec.safety(ss.active)
        if inertial is not None:
            inertial.command(cmd)  # what the vehicle flies until the next tick
        v_ref = None
        if velocity_mode:
            if cmd is None:
                vref.reset()
            else:
                v_ref = vref.advance(cmd, dt_ctrl)
                if n_hat is not None:
                    v_ref = v_ref + n_hat  # sent: the autopilot's estimate goes there
        rec.sample(t, state.position_m, state.velocity_m_s, cmd)
        if rec.arrived and declared:
            break
        if declared and not rec.arrived:
            speed = math.sqrt(float(state.velocity_m_s @ state.velocity_m_s))
            still_since = (still_since if still_since is not None else t) if speed < STILL_SPEED_M_S \
                else None
            if still_since is not None and t - still_since > FALSE_DECLARATION_GIVE_UP_S:
                break
        if unicycle:
            uc = _unicycle(hs, state, psi_prev, dt_ctrl, mission.control.k_v, mission.control.k_w)
            psi_prev = uc[2] if uc is not None else psi_prev
        for _ in range(PHYSICS_SUBSTEPS):
            if unicycle:
                speed, omega = (uc[0], uc[1]) if uc is not None and not declared else (0.0, 0.0)
                state = step_unicycle(state, speed, omega, dt_phys)
            else:
                # Velocity setpoints and the stop are flown by the autopilot's velocity loop,
                # on its estimate; acceleration setpoints are flown as they are.
                v_est = estimate.estimate(state.velocity_m_s)
                if declared:
                    # Handed over (arrival.then): the autopilot's Hold (LOITER) holds where
                    # the declaration was, on its position (GPS-corrected: the truth here);
                    # a zero-velocity stop on a biased estimate would drift for ever.
                    if hold_point is None:
                        hold_point = state.position_m.copy()
                    accel = position_hold_accel(hold_point, state.position_m, v_est,
                                                vparams.max_accel_m_s2)
                elif cmd is None:
                    accel = velocity_hold_accel(v_est, vparams.max_accel_m_s2)
                elif v_ref is not None:
                    accel = velocity_loop_accel(v_ref, cmd, v_est)
                else:
                    accel = cmd
                gust = gust_step(gust, veh.gust, dt_phys, streams.gust)
                state = step(state, accel, dt_phys, vparams, wind + gust)
            estimate.step(dt_phys)
            n_tick += 1
            t = n_tick * dt_phys
            if t + 1e-9 >= next_capture:
                next_capture += dt_cam
                truth = cam.truth(state.position_m)
                inside = in_cone(truth, axis, cam.params.fov_rad)
                rec.frame(t, fov_margin_deg(truth, cam.params.fov_rad), not bool(inside.all()),
                          float(fov_excess_deg(truth, axis, cam.params.fov_rad)))
                frame = (cam.capture(t, state.position_m, axis, truth=truth) if capture is None
                         else capture(t, state, axis, truth))
                pending.append((t + cam.params.latency_s, frame))
    return EpisodeResult(metrics=rec.finish(), trace=rec.trace, sim_time_s=t)


def unicycle_model(world: World) -> bool:
    """Whether ``world``'s vehicle is the planar unicycle (no acceleration setpoints)."""
    return world.vehicle.model == "unicycle"


def _unicycle(
    hs: HomingStep, state: VehicleState, psi_prev: float | None, dt_s: float, k_v: float,
    k_w: float,
) -> tuple[float, float, float] | None:
    """(speed, turn rate, psi) of eq. (unicycle) from the field, None without a field."""
    fv = hs.field
    if fv is None:
        return None
    speed, omega, psi = unicycle_from_field(
        fv.f, fv.v, fv.v_star, np.float64(fv.delta_min), np.float64(state.heading_rad),
        np.float64(math.nan if psi_prev is None else psi_prev), dt_s, k_v, k_w)
    return float(speed), float(omega), float(psi)
