# The default world (the example of docs/usage.md): three landmarks on the ground,
# home 15 m up (every landmark within fov/2 - 10 deg of the mean home bearing), start
# 13.7 m away. The contract example (home 10 m up) puts landmark A 47 deg off the mean
# bearing, outside a 90 deg cone centred by the gimbal rule, so `homing check` refuses it.
landmarks: {A: [5, -8, 0], B: [4, 9, 0], C: [-10, 1, 0]}
home: [0, 0, -15]
start: [12, 6, -18]
start_velocity: [0, 0, 0]
mission: ../missions/default.yaml
camera:
  fov_deg: 90
  rate_hz: 30
  noise_deg: 0.3
  dropout: 0.02
  latency_ms: 20
  false_rate: 0.0
  # `homing sim --camera render` (issue 14): markers of 3.0 m are >= 20 px across at the start
  render: {width: 640, height: 480, marker_size_m: 3.0, exposure_ms: 8, noise_grey: 2.0}
vehicle:
  accel_tau_s: 0.15
  max_accel: 5.0
  drag: 0.05
  wind: [0, 0, 0]
  gust: 0.0
  velocity_noise: 0.02
  # The autopilot's errors, as measured on ArduCopter SITL (docs/sitl.md): the velocity
  # estimate's bias (magnitude, seeded direction) and its slow walk; achieved acceleration
  # 1.05 x the command plus a constant offset (magnitude, seeded direction).
  velocity_bias_m_s: 0.03
  velocity_bias_walk_m_s: 0.01
  velocity_bias_tau_s: 60
  accel_scale: 1.05
  accel_offset_m_s2: 0.05
mavlink: {url: "udpout:127.0.0.1:14550", flavour: ardupilot}
zenoh: {listen: ["tcp/127.0.0.1:7447"]}
start_airborne: true
max_time_s: 120
arrival_radius_m: 0.3
