"""Recoverability labels of harsh starts (sim.lockstep.recoverability, issue 13)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sim.lockstep.recoverability import _fly, acquisition_s, recovery
from sim.lockstep.scenarios import edge_starts, widening_direction
from sim.lockstep.world import cone_offset, load_world

WORLDS = Path(__file__).resolve().parents[4] / "configs" / "worlds"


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
    """recovery(aim="enclosing"): the witness's camera on the centre of the smallest cone.
    At rest on default.yaml's harsh start (three landmarks, two on one side) the room is the
    geometry's, written out here: fov/2 minus the enclosing cone's half-angle, which is above
    the mean's room."""
    world = load_world(WORLDS / "default.yaml")
    start = edge_starts(world, 1, 0, 3.0, 10.0, (1.0, 2.0))[0]
    mean = recovery(world, start, np.zeros(3), 3.0)
    enclosing = recovery(world, start, np.zeros(3), 3.0, aim="enclosing")
    u = world.landmarks_m - start
    u /= np.linalg.norm(u, axis=1)[:, None]
    half = 0.5 * world.camera.fov_deg
    # The smallest cone of three bearings: the widest pair's midpoint cone, or the circle
    # through all three, whichever holds them all and is smaller.
    best = 180.0
    for i, j in ((0, 1), (0, 2), (1, 2)):
        c = (u[i] + u[j]) / np.linalg.norm(u[i] + u[j])
        best = min(best, float(np.degrees(np.arccos(np.clip(u @ c, -1, 1)).max())))
    n = np.cross(u[1] - u[0], u[2] - u[0])
    n = n / np.linalg.norm(n) * np.sign(n @ u[0])
    best = min(best, float(np.degrees(np.arccos(np.clip(u @ n, -1, 1)).max())))
    assert abs(enclosing.margin_deg - (half - best)) < 0.05
    assert mean.recoverable and enclosing.margin_deg > mean.margin_deg + 1.0
