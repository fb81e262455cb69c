# The harsh bench (issue 13): starts near the camera cone's edge (the worst landmark 1-6 deg
# inside the edge of the cone the gimbal centres there), 3-10 m from home and at least 1 m
# from every landmark, moving at 0-5 m/s (control.max_speed) along the direction that widens
# the landmarks' cone fastest (toward the FOV obstacle set) and along a random one; the 3-D
# shipped worlds and 10 seeded random worlds (3-8 landmarks, 8-20 m up). Each start is
# labelled recoverable or not (sim/lockstep/recoverability.py: some acceleration history
# within control.max_accel, starting when the tracker first confirms the landmarks, keeps
# every landmark 0.5 deg inside the cone), so that the table reports violations on the
# recoverable starts apart. Controllers: the paper's field, the robust field (the mission
# default), the robust field without its FOV guard, the robust field with the safety filter
# (companion/core/safety.py), and the FOV-unaware peers ALV and TD14.
# Run: homing bench configs/bench/harsh.yaml  (docs/safety.md: the measured table)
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
recoverability_camera: tracked  # label each episode on the camera as built too (both columns)
noise_deg: [0.0, 0.5, 2.0]
dropout: [0.0]
controllers: [paper, robust, robust-noguard, robust+safety, alv, tron]
seed: 0
bearing_filter: tracker
tracker_engine: stacked
max_time_s: 60.0
