# The companion's default mission: the robust field (the documented defaults, docs/configuration.md).
# landmarks / home.bearings / fov_deg match configs/worlds/default.yaml; a world that
# names this file replaces them with its own truth.
landmarks: [A, B, C]
home:
  bearings:
    A: [0.2822, -0.4515, 0.8465]
    B: [0.2229, 0.5016, 0.8359]
    C: [-0.5538, 0.0554, 0.8308]
fov_deg: 90
field:
  eps: auto
  terminal: linear
  range_proxy: mean
  guard_margin: 0.01
  # c_t in g_t = min(1, c_t sqrt(1 - v.v*)) (1: the paper's): a stiffer tangential pull near home
  tangential_gain: 3.0
control:
  # Stiffer than the code defaults (3 and 1.2/s, 2.7-2.8x the physical floor): with the safety
  # filter guarding the cone, 9 and 2.2/s home in under 2x the floor on the standard bench,
  # every start arrived and declared at 0 and 0.5 deg, no cone violation; the command then
  # reaches max_accel (a 17 deg tilt) on every flight (docs/benchmarks.md, "Faster homing").
  accel_gain: 9.0
  damping: 2.2
  max_accel: 3.0
  max_speed: 5.0
  rate_hz: 50
  # Integral action on the field near home: removes the offset a biased velocity estimate or a
  # thrust error leaves (0 turns it off; it must exceed 1 / damping).
  integral_time_s: 8.0
  integral_max_accel: 0.6
  integral_zone: 0.15
arrival:
  # 0.5, not the code default 1.0: bearings have no scale, so an angle threshold is a
  # lateral distance proportional to the range; at 20 m up, 1 deg let the companion
  # declare 0.34 m from home (10 of 80 random-world starts); 0.5 deg declared every one
  # within 0.3 m (README, "Arrival thresholds").
  max_angle_deg: 0.5
  max_delta: 0.005
  max_speed: 0.2
  hold_s: 1.0
  then: hold
mavlink:
  url: udpin:127.0.0.1:14550
  autopilot: ardupilot
  signing_key_file: null
zenoh:
  mode: peer
  connect: [tcp/127.0.0.1:7447]
  listen: []
  bearings_key: homing/bearings
  status_key: homing/status
tracker:
  noise_deg: 0.5
  hold_s: 0.3
gimbal:
  enabled: true
  rate_hz: 10
timeouts:
  bearings_s: 0.5
  autopilot_s: 3.0
safety:
  # The FOV safety filter between the law and the setpoint (companion/core/safety.py,
  # docs/safety.md): keeps every landmark margin_deg inside the camera cone. auto (the
  # default): on where the margin leaves room at home, else off (`homing check` says which);
  # true: on, and a margin with no room is an error; false: off.
  enabled: auto
  margin_deg: 2.0
