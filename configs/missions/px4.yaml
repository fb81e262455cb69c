# The companion's mission for PX4 (OFFBOARD): the default mission with velocity setpoints.
# Measured against PX4 SITL (SIH quad, bench/sitl_flight.py, README "Arriving on real
# autopilots"): with acceleration-only setpoints PX4 does not compensate drag or thrust
# errors and the law damps on an EKF velocity whose error spread was 0.13-0.37 m/s; the
# vehicle wandered 1-2 m and never declared. With velocity setpoints (the law integrated into
# a velocity reference, the acceleration as feed-forward) PX4's own velocity loop does that
# work, and the companion declared 0.15 m from home.
#
# Twice the default mission's stiffness near home (field.tangential_gain 6, control.accel_gain 6):
# with velocity setpoints the vehicle's true velocity is the reference minus the estimate's error
# b(t), and the position loop near home is first order with bandwidth a = K / damping (K: the
# law's acceleration per metre off home). Its wander is about b / a, and PX4's error walks
# (spread 0.13-0.37 m/s, correlated over about 2 s): at the default stiffness (a about 0.25 1/s
# at 15 m up) the mock of configs/worlds/px4_sih.yaml wandered 0.3-1.2 m about home and declared
# in 29 of 40 noisy starts; at twice the stiffness in 80 of 80 (noise off and 0.5 deg), farthest
# declaration 0.24 m, T50 14.5 s (was 38.9 s). Measured 2026-12-16 with the lockstep of
# tests/closed_loop/test_lockstep_closed_loop.py at 80 starts. Not for narrow-FOV planar worlds:
# on the paper_fig3 2-D worlds with PX4's errors the faster approach broke the cone in 11 of 20
# starts (0 of 20 at the default gains); the FOV safety filter (issue 13) is the way there.
# So the filter is on here (safety.enabled: true). Measured with it (bench/px4_fig3_safety.py,
# docs/safety.md, bench/results/px4_fig3_safety_2026-12-16c.txt): on that world the starts
# leaving the cone fall from 12 / 13 to 1 / 1 of 20 (0 / 0.5 deg noise), arrival 18 / 19 ->
# 20 / 19 of 20, declared 15 / 17 -> 19 / 15; on px4_sih in lockstep nothing changes (40 / 40
# arrived and declared, noise off and 0.5 deg with 5 % dropouts). At 2 deg nothing arrives on
# that world either way.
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
  # c_t in g_t = min(1, c_t sqrt(1 - v.v*)) (1: the paper's): a stiffer tangential pull near home.
  # 6 here, not the default mission's 3 (and accel_gain 6, not 3): see the header.
  tangential_gain: 6.0
control:
  accel_gain: 6.0
  damping: 1.2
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
  url: udpin:127.0.0.1:14540   # PX4's onboard (API) link
  autopilot: px4
  setpoint: velocity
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
safety:
  # The FOV safety filter (companion/core/safety.py, docs/safety.md): keeps every landmark
  # margin_deg inside the camera cone against this mission's faster approach (see the header).
  enabled: true
  margin_deg: 2.0
timeouts:
  bearings_s: 0.5
  autopilot_s: 3.0
