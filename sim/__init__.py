"""Hardware-free world for homing: vehicle, camera, mock autopilot, lockstep."""
