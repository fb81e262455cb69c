"""The mock autopilot (ArduCopter-like or PX4-like): :mod:`.mock` (state machine),
:mod:`.commands` (COMMAND_LONG), :mod:`.guidance` (setpoint rules and controllers),
:mod:`.streams` (telemetry schedule), :mod:`.gimbal`, and :mod:`.node` (``homing sim``)."""
