"""Recoverability labels of harsh starts (sim.lockstep.recoverability, issue 13)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sim.lockstep.engine import EpisodeSpec, run_episode
from sim.lockstep.recoverability import (
    SEGMENT_S,
    SEGMENTS,
    Recovery,
    _fly,
    acquisition_s,
    recovery,
    replay_frames_out,
)
from sim.lockstep.scenarios import edge_starts, widening_direction
from sim.lockstep.world import cone_offset, load_world

WORLDS = Path(__file__).resolve().parents[4] / "configs" / "worlds"

# Harsh-bench starts (configs/bench/harsh.yaml; printed from its Bench): position, velocity.
FIG3_START_3 = (np.array([-0.80030987, 2.94686249, -1.21616199]),
                np.array([2.12165543, -1.26681905, -3.6762682]))
FOUR_START_2 = (np.array([-2.80130448, 2.72185937, -8.9855712]),
                np.array([0.37737898, -0.35633039, 3.46820285]))


def test_acquisition_is_the_trackers_confirmation_and_latency_in_control_ticks() -> None:
    world = load_world(WORLDS / "four_10m.yaml")
    # 3 frames to confirm (2 intervals of 1/30 s) and 20 ms latency: 86.7 ms, rounded up
    # to the 50 Hz control tick: 0.1 s.
    assert abs(acquisition_s(world) - 0.1) < 1e-12


def test_a_start_at_rest_inside_the_cone_is_recoverable_by_holding() -> None:
    world = load_world(WORLDS / "four_10m.yaml")
    start = edge_starts(world, 1, 0, 3.0, 10.0, (1.0, 3.0))[0]
    verdict = recovery(world, start, np.zeros(3), 3.0)
    assert verdict.recoverable and verdict.method == "brake"
    assert 1.0 <= verdict.margin_deg <= 3.0 + 1e-6


def test_fast_toward_the_obstacle_set_at_the_edge_is_not_recoverable() -> None:
    world = load_world(WORLDS / "four_10m.yaml")
    start = edge_starts(world, 1, 0, 3.0, 10.0, (0.5, 1.0))[0]
    v0 = 5.0 * widening_direction(world, start)
    verdict = recovery(world, start, v0, 3.0)
    assert not verdict.recoverable and verdict.margin_deg < 0.0
    # The same start slowly: braking at once keeps it (the label depends on the speed).
    slow = recovery(world, start, 0.2 * widening_direction(world, start), 3.0)
    assert slow.recoverable


def test_the_witness_margin_is_the_truth_flights() -> None:
    world = load_world(WORLDS / "four_10m.yaml")
    start = world.home_m
    # At rest at home the vehicle stays: the margin is the home's, from the geometry.
    worst, _ = cone_offset(start, world.landmarks_m, world.landmark_ids)
    still = _fly(world, start, np.zeros(3), np.zeros((1, 0, 3)), 3.0, 2.0)
    assert abs(np.degrees(still[0]) - (world.camera.fov_deg / 2 - np.degrees(worst))) < 1e-9
    out = widening_direction(world, start)
    braked = _fly(world, start, 2.0 * out, np.zeros((1, 0, 3)), 3.0, 3.0)
    pushed = _fly(world, start, 2.0 * out, np.tile(3.0 * out, (1, 6, 1)), 3.0, 3.0)
    # Moving outward costs margin; pushing outward for 1.5 s before braking costs more.
    assert pushed[0] < braked[0] < still[0]


def test_the_enclosing_aim_gives_a_witness_at_least_the_means_room() -> None:
    """recovery(aim="enclosing"): the witness's camera on the centre of the smallest cone,
    once re-aimed. At rest on default.yaml's harsh start (three landmarks, two on one side)
    both witnesses have the mean's room, written out here from the geometry, because every
    camera starts on the truth mean (as in the engines) and the vehicle does not move; the
    enclosing cone (geometry) has more than 1 deg more, and that room is what a moving start
    gets once the camera is re-aimed: on four_10m's harsh start 2 braking keeps every landmark
    in the enclosing-aimed camera and not in the mean-aimed one."""
    world = load_world(WORLDS / "default.yaml")
    start = edge_starts(world, 1, 0, 3.0, 10.0, (1.0, 2.0))[0]
    mean = recovery(world, start, np.zeros(3), 3.0)
    enclosing = recovery(world, start, np.zeros(3), 3.0, aim="enclosing")
    u = world.landmarks_m - start
    u /= np.linalg.norm(u, axis=1)[:, None]
    half = 0.5 * world.camera.fov_deg
    v = u.sum(axis=0) / np.linalg.norm(u.sum(axis=0))
    mean_room = half - float(np.degrees(np.arccos(np.clip(u @ v, -1, 1)).max()))
    # The smallest cone of three bearings: the widest pair's midpoint cone, or the circle
    # through all three, whichever holds them all and is smaller.
    best = 180.0
    for i, j in ((0, 1), (0, 2), (1, 2)):
        c = (u[i] + u[j]) / np.linalg.norm(u[i] + u[j])
        best = min(best, float(np.degrees(np.arccos(np.clip(u @ c, -1, 1)).max())))
    n = np.cross(u[1] - u[0], u[2] - u[0])
    n = n / np.linalg.norm(n) * np.sign(n @ u[0])
    best = min(best, float(np.degrees(np.arccos(np.clip(u @ n, -1, 1)).max())))
    assert mean.recoverable and enclosing.recoverable
    assert abs(mean.margin_deg - mean_room) < 0.05
    assert abs(enclosing.margin_deg - mean_room) < 0.05
    assert half - best > mean_room + 1.0
    four = load_world(WORLDS / "four_10m.yaml")
    start, v0 = FOUR_START_2
    assert recovery(four, start, v0, four.mission.control.max_accel, aim="enclosing").recoverable
    assert not recovery(four, start, v0, four.mission.control.max_accel, aim="mean").recoverable



def test_no_witness_beats_the_frame_taken_at_the_acquisition_instant() -> None:
    """1.5 m from a landmark at 4.4 m/s (paper_fig3_3d), the frame the camera takes at the end
    of the acquisition (t = 0.1 s) is taken with the gimbal still where it was at the start: no
    controller has acted yet, so no witness can have a margin above that frame's. Measured
    here with the lockstep engine (its own vehicle and camera code): it already has a landmark
    outside the cone, so the start is not recoverable. A witness whose camera is re-aimed
    before that frame (one step too early) would call it recoverable with 8 deg to spare."""

    world = load_world(WORLDS / "paper_fig3_3d.yaml")
    start, v0 = FIG3_START_3
    blind = run_episode(EpisodeSpec(world=world, start_m=start, start_velocity_m_s=v0,
                                    noise_deg=0.0, max_time_s=acquisition_s(world) - 1e-6,
                                    perfect_vehicle=True, velocity_noise_m_s=0.0))
    excess = blind.metrics["max_fov_excess_deg"]
    assert blind.metrics["fov_violations"] >= 1 and excess > 0.3
    for aim in ("mean", "enclosing"):
        verdict = recovery(world, start, v0, world.mission.control.max_accel, aim=aim)
        assert not verdict.recoverable
        assert verdict.margin_deg <= -excess + 0.05


def test_a_witness_replayed_through_the_companions_camera() -> None:
    """four_10m harsh start 2 (3.5 m/s): braking at once keeps every landmark 0.58 deg inside
    the cone on the truth. Flown through the companion's camera, tracker and aim
    (replay_frames_out), the witness still holds at 0 deg noise, not at 2 deg (the tracked
    aim wanders by more than the room); and the replay flies the witness's plan, not the law:
    a plan that pushes toward the obstacle set for 1.5 s loses landmarks."""
    world = load_world(WORLDS / "four_10m.yaml")
    start, v0 = FOUR_START_2
    a = world.mission.control.max_accel
    verdict = recovery(world, start, v0, a, aim="enclosing")
    assert verdict.recoverable and verdict.method == "brake" and verdict.margin_deg < 1.0
    assert replay_frames_out(world, start, v0, verdict, a, "enclosing", 0.0, 0.0, 3375702848,
                             "stacked") == 0
    assert replay_frames_out(world, start, v0, verdict, a, "enclosing", 2.0, 0.0, 2290680360,
                             "stacked") > 0
    out = tuple(float(x) for x in a * widening_direction(world, start))
    push = Recovery(True, "search", 0.0, plan=(out,) * SEGMENTS,
                    horizon_s=verdict.horizon_s + SEGMENTS * SEGMENT_S)
    assert replay_frames_out(world, start, v0, push, a, "enclosing", 0.0, 0.0, 3375702848,
                             "stacked") > 20
