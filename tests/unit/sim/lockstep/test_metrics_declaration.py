"""The truth at the companion's declaration: distance from home and speed (issue 21), both
recorders, hand-computed values."""

from __future__ import annotations

import numpy as np

from sim.lockstep.metrics import METRIC_KEYS, BatchRecorder, EpisodeRecorder

HOME = np.array([0.0, 0.0, -10.0])


def test_episode_recorder_keeps_the_truth_speed_of_the_first_declaration() -> None:
    rec = EpisodeRecorder(HOME, 0.3, keep_trace=False)
    rec.sample(0.0, HOME, np.zeros(3), None)
    rec.declare(1.0, HOME + np.array([0.3, 0.4, 0.0]), np.array([0.12, 0.0, -0.16]))  # |v| = 0.2
    rec.declare(2.0, HOME, np.zeros(3))  # a later verdict changes nothing
    m = rec.finish()
    assert set(m) == set(METRIC_KEYS)
    assert m["error_at_declaration_m"] == 0.5
    assert m["speed_at_declaration_m_s"] == 0.2


def test_episode_recorder_without_a_declaration_or_a_velocity_says_none() -> None:
    rec = EpisodeRecorder(HOME, 0.3, keep_trace=False)
    rec.sample(0.0, HOME, np.zeros(3), None)
    assert rec.finish()["speed_at_declaration_m_s"] is None
    rec.declare(1.0, HOME)  # a caller that knows no velocity (the process demo)
    m = rec.finish()
    assert m["declared_arrived"] and m["speed_at_declaration_m_s"] is None


def test_batch_recorder_keeps_each_rows_truth_speed_at_its_declaration() -> None:
    home = np.tile(HOME, (3, 1))
    rec = BatchRecorder(home, np.full(3, 0.3))
    vel = np.array([[0.0, 0.3, 0.4], [0.05, 0.0, 0.0], [1.0, 0.0, 0.0]])
    rec.sample(0.0, home, vel, np.zeros((3, 3)), np.zeros(3, dtype=bool))
    rec.declare(0.5, home, vel, np.array([True, False, False]))
    rec.declare(1.0, home, vel * 2.0, np.array([True, True, False]))  # row 0 declared already
    out = rec.finish_rows(np.arange(3))
    assert [m["speed_at_declaration_m_s"] for m in out] == [0.5, 0.1, None]
    assert all(set(m) == set(METRIC_KEYS) for m in out)
