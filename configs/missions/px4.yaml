# The companion's mission for PX4 (OFFBOARD): only what a user must set. `mavlink.autopilot: px4`
# brings PX4's defaults (companion/autopilot_defaults.py, where they were measured): acceleration
# setpoints damped on the velocity from the bearings and the commanded accelerations
# (control.velocity_source: bearings_inertial), a stiffer and faster law near home (field.tangential_gain 6,
# control.accel_gain 20, control.damping 4, shrinking with the landmarks' range below 15 m:
# control.gain_schedule range), field.guard min, arrival.max_angle_deg 0.5, the arrival test's
# speed at every tick the filter's plus one of its sigma (arrival.speed_sigmas 1, not the report:
# arrival.every_tick false), and PX4's onboard (API) link
# udpin:127.0.0.1:14540; the FOV safety filter is on (safety.enabled: auto, room at home).
# A key set here wins over them; `homing check` prints every value in force and where it
# came from.
# landmarks / home.bearings / fov_deg match configs/worlds/default.yaml; a world that
# names this file replaces them with its own truth.
landmarks: [A, B, C]
home:
  bearings:
    A: [0.2822, -0.4515, 0.8465]
    B: [0.2229, 0.5016, 0.8359]
    C: [-0.5538, 0.0554, 0.8308]
fov_deg: 90
mavlink:
  autopilot: px4
