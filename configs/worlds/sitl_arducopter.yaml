# ArduCopter SITL's flight of issue 10, as a world: 4 landmarks on the ground at the corners
# of a 12 m square, home 12 m above its centre, start 11.5 m from home (4 m higher),
# noise-free bearings (the run's camera was the truth), and the autopilot's errors as
# measured there (docs/sitl.md): hovering still, LOCAL_POSITION_NED read 0.022 m/s
# (here from the start toward home), 1.05 x the acceleration asked. The law shipped until
# 2026-12-15 stalled 0.18 m from home against it and never declared (tests/closed_loop).
landmarks: {NE: [6, 6, 0], SE: [-6, 6, 0], SW: [-6, -6, 0], NW: [6, -6, 0]}
home: [0, 0, -12]
start: [9, -6, -16]
camera: {fov_deg: 100, noise_deg: 0.0, dropout: 0.0}
vehicle:
  velocity_noise: 0.005
  velocity_bias_m_s: [-0.0183, 0.0122, 0.0]
  velocity_bias_walk_m_s: 0.002
  velocity_bias_tau_s: 60
  accel_scale: 1.05
  accel_offset_m_s2: 0.0
max_time_s: 200
