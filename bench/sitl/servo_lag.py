"""A hobby servo's lag for ``--mount servo``: the angle follows the commanded one late and slowly.

ArduCopter SITL's servo outputs have no dynamics: the bench reads a pulse and the renderer puts
the camera there at once. With ``--servo-slew-deg-s`` / ``--servo-delay-ms`` the rendered
camera follows its pulses through :class:`ServoLag` instead: each servo starts ``delay_s`` after
its pulse changes and turns at most ``slew_deg_s`` (the model and its step response:
:mod:`companion.detect.servo_model`, the product's, which ``homing detect`` runs on
ArduCopter's report with ``attitude.servo_slew_deg_s`` / ``servo_delay_ms``: one model, so a
detector configured to the bench's servo predicts it exactly, up to the timing of the messages).

ArduCopter's own report (GIMBAL_DEVICE_ATTITUDE_STATUS, the demanded angles) does not see the
lag: the renderer's camera follows this model, the detector reads the report, and the
difference is the error a vehicle with such a gimbal has.
"""

from __future__ import annotations

from companion.detect.servo_model import ServoDynamics, ServoLag

__all__ = ["ServoDynamics", "ServoLag"]
