"""The detector's MAVLink decoding: gimbal status with flags and delta_yaw, ATTITUDE."""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.detect.attitude import GimbalStatus, VehicleAttitude
from companion.detect.geometry import quat_from_euler
from companion.detect.mavlink_attitude import AttitudeCodec
from companion.protocol.mavlink_codec import MavlinkCodec
from companion.protocol.mavlink_events import AutopilotHeartbeat


def test_gimbal_status_and_attitude_decode_in_full() -> None:
    ap = MavlinkCodec(1, 1)
    q = quat_from_euler(0.1, -0.6, 1.3)
    sender = mav.MAVLink(None, srcSystem=1, srcComponent=154)
    frames = [
        sender.gimbal_device_attitude_status_encode(0, 0, 4321, 32, [float(c) for c in q], 0.0,
                                                    0.0, 0.0, 0, 0.75, math.nan).pack(sender),
        ap.attitude(4330, 0.05, -0.1, 2.0),
        ap.heartbeat(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 4, 4),
    ]
    codec = AttitudeCodec(1, 100)
    for f in frames:
        codec.receive_data(bytes(f), frame_boundary=True)
    events = list(codec.events())
    g, a, hb = events
    assert isinstance(g, GimbalStatus) and g.boot_s == 4.321 and g.flags == 32
    assert g.delta_yaw_rad == 0.75 and np.allclose(g.q, q, atol=1e-6)
    assert isinstance(a, VehicleAttitude) and a.boot_s == 4.33
    assert np.allclose(a.q_ned_body, quat_from_euler(0.05, -0.1, 2.0), atol=1e-6)
    assert isinstance(hb, AutopilotHeartbeat)  # the base codec still decodes the rest


def test_a_gimbal_quaternion_that_is_not_a_rotation_is_counted_not_raised() -> None:
    sender = mav.MAVLink(None, srcSystem=1, srcComponent=154)
    frame = sender.gimbal_device_attitude_status_encode(0, 0, 1, 64, [0.0, 0.0, 0.0, 0.0], 0.0,
                                                        0.0, 0.0, 0).pack(sender)
    codec = AttitudeCodec(1, 100)
    codec.receive_data(bytes(frame), frame_boundary=True)
    assert list(codec.events()) == [] and codec.stats.invalid_values == 1
