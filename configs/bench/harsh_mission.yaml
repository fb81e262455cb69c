# The harsh bench for the mission law (issue 21 section 4): configs/bench/harsh_tracked_enclosing.yaml
# (the harsh bench's 150 starts, noise and seeds, labelled on the enclosing-aimed witness, per
# episode on the camera as built and on the truth) with `robust+enclosing` (the robust field at
# the mission's gains, enclosing aim, no safety filter) and `mission` (what the mission file
# flies: its gains, aim and safety filter). Run: homing bench configs/bench/harsh_mission.yaml
# The harsh bench (configs/bench/harsh.yaml: its 150 starts, noise and seeds) labelled per episode
# on the camera as built: a start recoverable on the truth (the witness camera on the centre of
# the smallest enclosing cone, recoverability_aim: enclosing) counts as recoverable in a condition
# only if its witness, flown through the companion's own camera, tracker and gimbal rule with that
# condition's noise and seed, keeps every landmark in view (recoverability_camera: tracked;
# sim/lockstep/recoverability.py). Flown by the enclosing-aim laws, without and with the filter.
# Run: homing bench configs/bench/harsh_tracked_enclosing.yaml  (docs/safety.md)
worlds:
  - ../worlds/default.yaml
  - ../worlds/four_10m.yaml
  - ../worlds/six.yaml
  - ../worlds/near_coincident.yaml
  - ../worlds/paper_fig3_3d.yaml
random_worlds: 10
random_world_seed: 100
starts: 5
start_seed: 0
min_dist_m: 3.0
max_dist_m: 10.0
edge_deg: [1.0, 6.0]
start_speed_m_s: [0.0, 5.0]
start_directions: [widening, random]
recoverability: true
recoverable_margin_deg: 0.5
recoverability_aim: enclosing
recoverability_camera: tracked
noise_deg: [0.0, 0.5, 2.0]
dropout: [0.0]
controllers: [robust+enclosing, mission]
seed: 0
bearing_filter: tracker
tracker_engine: stacked
max_time_s: 60.0
