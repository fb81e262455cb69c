# Issue 10: the standard bench's worlds, starts and camera conditions with the autopilot's
# errors on (the worlds' SITL-like velocity-estimate bias, acceleration scale and offset) and
# off, for the mission law (robust: tangential_gain 3, integral action) and the laws it
# replaces: robust-no-integral, and robust-classic (the law shipped until 2026-12-15, which
# stalled against ArduCopter SITL). Same seeds for every law and for errors on and off.
# Run: homing bench configs/bench/autopilot_errors.yaml
worlds:
  - ../worlds/default.yaml
  - ../worlds/four_10m.yaml
  - ../worlds/six.yaml
  - ../worlds/near_coincident.yaml
  - ../worlds/sitl_arducopter.yaml
  - ../worlds/paper_fig3_3d.yaml
starts: 100
start_seed: 0
min_dist_m: 5.0
max_dist_m: 15.0
margin_deg: 5.0
noise_deg: [0.0, 0.5, 2.0]
dropout: [0.0, 0.1]
vehicle_errors: [true, false]
controllers: [robust, robust-no-integral, robust-classic]
seed: 0
bearing_filter: tracker
tracker_engine: stacked
