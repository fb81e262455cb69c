"""The pan-tilt command keeps the mount's pan put: no swing near the nadir, no wrap at +-180 deg.

The geometry is the test's own: the wanted axis from an angle off the nadir and an azimuth, the
commanded axis from the command's pitch and yaw, and the pan ArduPilot's servo mount makes of
an earth-frame yaw (``wrap_PI(yaw - ahrs yaw)`` limited to the pan range:
``AP_Mount_Backend::MountTarget::get_bf_yaw``, ``AP_Mount_Servo::update_angle_outputs``).
The old rule (the axis itself, its yaw held within 2 deg of the nadir) is run on the same
sequences to show that each one does swing or wrap it.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from companion.core.aim_yaw import command_pitch_yaw
from companion.core.pan_aim import PAN_MARGIN_DEG, pan_command, tolerance_rad

D = math.radians


def _axis(off_nadir_deg: float, azimuth_deg: float) -> np.ndarray:
    e, a = D(off_nadir_deg), D(azimuth_deg)
    return np.array([math.sin(e) * math.cos(a), math.sin(e) * math.sin(a), math.cos(e)])


def _commanded(pitch: float, yaw: float) -> np.ndarray:
    return np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw),
                     -math.sin(pitch)])


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(max(-1.0, min(1.0, float(a @ b)))))


def _ardupilot_pan_deg(yaw: float, heading: float) -> float:
    """The pan servo's demand for an earth-frame yaw: wrap to +-180 deg, then the +-180 range."""
    return math.degrees(min(max((yaw - heading + math.pi) % (2 * math.pi) - math.pi,
                                -math.pi), math.pi))


def _worst_step_deg(pans: list[float]) -> float:
    return max(abs(b - a) for a, b in itertools.pairwise(pans))


def _fly(axes: list[np.ndarray], headings: list[float], tol_deg: float
         ) -> tuple[list[float], list[float], list[float]]:
    """Both rules over a sequence: ArduPilot's pan under the old rule, the new rule's, and the
    new rule's axis errors (deg)."""
    old, new, err = [], [], []
    yaw_prev: float | None = None
    pan_prev: float | None = None
    for a, h in zip(axes, headings, strict=True):
        _pitch, yaw = command_pitch_yaw(a, yaw_prev)
        yaw_prev = yaw
        old.append(_ardupilot_pan_deg(yaw, h))
        c = pan_command(a, h, pan_prev, D(tol_deg))
        pan_prev = c.pan_rad
        new.append(_ardupilot_pan_deg(c.yaw_rad, h))
        assert new[-1] == pytest.approx(math.degrees(c.pan_rad), abs=1e-9)
        err.append(_angle_deg(_commanded(c.pitch_rad, c.yaw_rad), a))
    return old, new, err


def test_hovering_across_the_nadir_does_not_swing_the_pan() -> None:
    # The aim swings through the nadir and back, 8 deg each way, passing 0.3 deg beside it:
    # its azimuth flips by about 180 deg at every crossing.
    axes = []
    for k in range(200):
        x = math.tan(D(8.0)) * math.sin(2 * math.pi * k / 50)
        v = np.array([x, math.tan(D(0.3)), 1.0])
        axes.append(v / np.linalg.norm(v))
    headings = [D(30.0)] * len(axes)
    old, new, err = _fly(axes, headings, tol_deg=10.0)
    assert _worst_step_deg(old) > 150.0  # the old rule swings the pan half a turn
    assert _worst_step_deg(new) < 1e-9  # the new one never moves it
    assert max(err) <= 10.0 + 1e-9


def test_an_aim_behind_the_vehicle_does_not_wrap_the_pan() -> None:
    # Pitch -45 deg, the aim's azimuth sweeping 172 -> 188 -> 172 deg with the nose north: a
    # 10 deg tolerance lets the pan stay 14.2 deg off the aim there, enough to stay 5 deg
    # inside +-180 (further round, the pan has to go the other way: this mount cannot help it).
    az = [*np.arange(172.0, 188.0, 0.5), *np.arange(188.0, 171.9, -0.5)]
    axes = [_axis(45.0, a) for a in az]
    old, new, err = _fly(axes, [0.0] * len(axes), tol_deg=10.0)
    assert _worst_step_deg(old) > 300.0  # the old rule's pan turns the whole way round
    assert _worst_step_deg(new) <= 0.5 + 1e-9  # no more than the aim's own step
    assert max(abs(p) for p in new) <= 180.0 - PAN_MARGIN_DEG + 1e-9
    assert max(err) <= 10.0 + 1e-9


def test_a_heading_drifting_under_a_held_nadir_does_not_wrap_the_pan() -> None:
    # The aim straight down, first reached with the pan at -178 deg; then the heading drifts
    # 3 deg. The old rule holds the earth yaw, so the pan drifts across -180 deg; the new one
    # holds the pan.
    axes = [_axis(20.0, -148.0)] + [_axis(0.0, 0.0)] * 30
    headings = [D(30.0)] + [D(30.0 + 0.1 * k) for k in range(30)]
    old, new, _err = _fly(axes, headings, tol_deg=10.0)
    assert _worst_step_deg(old) > 300.0
    assert _worst_step_deg(new[1:]) < 1e-9
    assert abs(new[-1]) <= 180.0 - PAN_MARGIN_DEG + 1e-9


def _best_error_deg(a: np.ndarray, heading: float, pans_deg: np.ndarray) -> np.ndarray:
    """For each pan, the smallest angle (deg) from ``a`` of an axis the mount reaches with it,
    over tilts -90 .. 20 deg in 0.05 deg steps (brute force)."""
    tilt = np.radians(np.arange(-90.0, 20.0001, 0.05))
    yaw = heading + np.radians(pans_deg)
    d = np.stack([np.cos(tilt)[None, :] * np.cos(yaw)[:, None],
                  np.cos(tilt)[None, :] * np.sin(yaw)[:, None],
                  np.broadcast_to(-np.sin(tilt)[None, :], (len(yaw), len(tilt)))], axis=-1)
    return np.degrees(np.arccos(np.clip(np.max(d @ a, axis=1), -1.0, 1.0)))


def test_the_pan_is_the_nearest_one_that_keeps_the_axis_within_the_tolerance() -> None:
    rng = np.random.default_rng(7)
    pans = np.arange(-175.0, 175.0001, 0.1)
    for _ in range(12):
        off, az = rng.uniform(0.0, 60.0), rng.uniform(-180.0, 180.0)
        heading, prev = rng.uniform(-math.pi, math.pi), rng.uniform(-175.0, 175.0)
        tol = rng.uniform(5.0, 15.0)
        a = _axis(off, az)
        c = pan_command(a, heading, D(prev), D(tol))
        err = _angle_deg(_commanded(c.pitch_rad, c.yaw_rad), a)
        assert err <= tol + 1e-9
        assert c.error_rad == pytest.approx(D(err), abs=1e-9)
        assert abs(math.degrees(c.pan_rad)) <= 180.0 - PAN_MARGIN_DEG + 1e-9
        ok = pans[_best_error_deg(a, heading, pans) <= tol]
        nearest = ok[np.argmin(np.abs(ok - prev))]
        # No pan inside the window is nearer the previous one (grids of 0.1 and 0.05 deg).
        assert abs(math.degrees(c.pan_rad) - prev) <= abs(nearest - prev) + 0.2


def test_with_no_tolerance_the_command_is_the_axis() -> None:
    for off, az, heading in ((30.0, 100.0, 0.4), (60.0, -20.0, -2.0), (5.0, 170.0, 1.0)):
        a = _axis(off, az)
        c = pan_command(a, heading, D(90.0), 0.0)
        assert _angle_deg(_commanded(c.pitch_rad, c.yaw_rad), a) < 1e-6
        assert c.pitch_rad == pytest.approx(-D(90.0 - off))
        assert c.yaw_rad == pytest.approx(math.atan2(a[1], a[0]))


def test_the_tolerance_is_the_room_left_in_the_cone() -> None:
    # Four bearings 35 deg around an axis 10 deg off the nadir, one of them 40 deg off it.
    axis = _axis(10.0, 0.0)
    tilt = np.array([[math.cos(D(10.0)), 0.0, math.sin(D(10.0))], [0.0, 1.0, 0.0],
                     [-math.sin(D(10.0)), 0.0, math.cos(D(10.0))]])
    b = [tilt @ _axis(35.0, az) for az in (45.0, 135.0, 225.0)] + [tilt @ _axis(40.0, 315.0)]
    u = np.vstack(b)
    assert math.degrees(tolerance_rad(axis, u, D(90.0), D(10.0), D(3.0))) == \
        pytest.approx(45.0 - 3.0 - 40.0)
    assert math.degrees(tolerance_rad(axis, u, D(100.0), D(4.0), D(3.0))) == pytest.approx(4.0)
    assert tolerance_rad(axis, u, D(80.0), D(10.0), D(3.0)) == 0.0
    assert tolerance_rad(axis, None, D(90.0), D(10.0)) == 0.0
