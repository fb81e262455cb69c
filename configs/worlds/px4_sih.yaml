# PX4 SITL with its SIH quad (PX4 main of 2026-03), as the mock sees it: the default world's
# geometry on the PX4 flavour, with the estimation and actuation errors measured there
# (bench/sitl_flight.py, docs/sitl.md): hovering still, the reported
# velocity minus the truth had a mean of 0.06-0.13 m/s and a spread of 0.13 (N), 0.32-0.37
# (E) and 0.15-0.18 (D) m/s, correlated over seconds (an EKF's error, not white noise); the
# vehicle itself wandered 0.1-0.25 m/s in Hold; acceleration-only setpoints were not
# compensated for drag (0.6 m/s^2 for 3 s gave 0.37-0.55 m/s: linear drag about 1/s) and let
# the height sink (vz 0.4 m/s down). The companion flies it with configs/missions/px4.yaml.
landmarks: {A: [5, -8, 0], B: [4, 9, 0], C: [-10, 1, 0]}
home: [0, 0, -15]
start: [12, 6, -18]
mission: ../missions/px4.yaml
camera: {fov_deg: 90, rate_hz: 30, noise_deg: 0.3, dropout: 0.02, latency_ms: 20}
vehicle:
  accel_tau_s: 0.15
  max_accel: 5.0
  drag: 1.0
  gust: 0.0
  velocity_noise: 0.05
  velocity_bias_m_s: 0.08
  velocity_bias_walk_m_s: 0.2
  velocity_bias_tau_s: 2.0
  accel_scale: 1.0
  accel_offset_m_s2: [0.0, 0.0, 0.3]
mavlink: {url: "udpout:127.0.0.1:14540", flavour: px4}
zenoh: {listen: ["tcp/127.0.0.1:7447"]}
start_airborne: true
max_time_s: 120
arrival_radius_m: 0.3
