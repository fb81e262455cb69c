# The standard bench's worlds, starts, seeds and camera conditions (configs/bench/standard.yaml)
# for the mission law only (issue 21 section 4): `robust` (the robust field with the mission's
# gains, the safety filter off, as in the standard bench) and `mission` (exactly what the
# mission file flies: its gains, its aim and its safety filter, on by default). The worlds'
# autopilot errors on (the ArduCopter-like default). Run:
#   homing bench configs/bench/standard_mission.yaml
worlds:
  - ../worlds/default.yaml
  - ../worlds/four_10m.yaml
  - ../worlds/six.yaml
  - ../worlds/near_coincident.yaml
  - ../worlds/paper_fig3_2d.yaml
  - ../worlds/paper_fig3_3d.yaml
  - ../worlds/paper_fig3_unicycle.yaml
starts: 100
start_seed: 0
min_dist_m: 5.0
max_dist_m: 15.0
margin_deg: 5.0
noise_deg: [0.0, 0.5, 2.0]
dropout: [0.0, 0.1]
controllers: [robust, mission]
seed: 0
bearing_filter: tracker
tracker_engine: stacked
