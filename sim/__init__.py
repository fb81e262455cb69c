"""Hardware-free world for homing, one package per subsystem.

- :mod:`sim.lockstep`: the world file, the vehicle dynamics, truth, metrics,
  scenarios and the lockstep engine (simulated time, no sockets).
- :mod:`sim.camera`: the bearing camera model and its Zenoh node.
- :mod:`sim.autopilot`: the mock ArduPilot/PX4 autopilot (state machine,
  commands, guidance, telemetry streams, gimbal) and the ``homing sim`` node.
- :mod:`sim.bench`: bench files, tables, merging, batch execution and the
  peer laws from the literature.
- :mod:`sim.demo`: ``homing demo``, simulator and companion as processes.

Dependencies point one way: lockstep <- camera <- autopilot <- demo, and
lockstep, camera <- bench; nothing here imports :mod:`companion.cli`.
"""
