"""The homing law's gimbal rule: aim at the mean of the tracked and remembered bearings, and
leave the gimbal alone while acquiring (some landmark never tracked yet, at most ACQUIRE_S)."""

from __future__ import annotations

import numpy as np

from companion.core.control import gimbal_axis
from companion.core.homing import ACQUIRE_S, HomingLaw, HomingParams
from companion.core.types import TrackedBearings

IDS = ("A", "B", "C")
HOME = np.array([[0.5, 0.0, 0.866], [-0.25, 0.433, 0.866], [-0.25, -0.433, 0.866]])
U = np.array([[0.6, 0.1, 0.79], [-0.2, 0.5, 0.84], [-0.3, -0.4, 0.87]])
U /= np.linalg.norm(U, axis=1, keepdims=True)


def law() -> HomingLaw:
    return HomingLaw(HomingParams(landmark_ids=IDS, home_bearings=HOME, fov_rad=np.radians(100.0),
                                  eps=0.05))


def tracked(t: float, ids: tuple[str, ...]) -> TrackedBearings:
    rows = [IDS.index(i) for i in ids]
    return TrackedBearings(stamp_s=t, landmark_ids=ids, bearings_ned=U[rows])


def test_all_tracked_at_once_aims_at_their_mean_immediately() -> None:
    hs = law().step(tracked(5.0, IDS), np.zeros(3))
    assert hs.gimbal_axis_ned is not None
    np.testing.assert_allclose(hs.gimbal_axis_ned, gimbal_axis(U), atol=1e-12)


def test_gimbal_left_alone_while_a_landmark_was_never_tracked_then_aims_after_the_window() -> None:
    h = law()
    for t in (10.0, 10.3, 10.0 + ACQUIRE_S - 0.01):
        assert h.step(tracked(t, ("B", "C")), np.zeros(3)).gimbal_axis_ned is None
    late = h.step(tracked(10.0 + ACQUIRE_S, ("B", "C")), np.zeros(3)).gimbal_axis_ned
    assert late is not None  # a landmark hidden from the start does not hold the gimbal for ever
    np.testing.assert_allclose(late, gimbal_axis(U[1:]), atol=1e-12)


def test_acquisition_ends_when_the_last_landmark_is_tracked() -> None:
    h = law()
    assert h.step(tracked(0.0, ("B", "C")), np.zeros(3)).gimbal_axis_ned is None
    axis = h.step(tracked(0.1, IDS), np.zeros(3)).gimbal_axis_ned
    assert axis is not None
    np.testing.assert_allclose(axis, gimbal_axis(U), atol=1e-12)


def test_a_lost_landmark_keeps_its_remembered_bearing_in_the_aim() -> None:
    h = law()
    h.step(tracked(0.0, IDS), np.zeros(3))
    axis = h.step(tracked(0.5, ("B", "C")), np.zeros(3)).gimbal_axis_ned
    assert axis is not None
    np.testing.assert_allclose(axis, gimbal_axis(U), atol=1e-12)  # A remembered where it was
    assert not np.allclose(axis, gimbal_axis(U[1:]))
