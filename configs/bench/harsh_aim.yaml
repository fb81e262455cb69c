# The harsh bench (configs/bench/harsh.yaml: the same worlds, starts, noise and seeds) flown with
# the gimbal's two aims (issue 13, companion/core/aim.py, mission key gimbal.aim): the mean
# bearing (as shipped) and the centre of the bearings' smallest enclosing cone, each without
# and with the safety filter. The recoverability labels are harsh.yaml's (the witness's camera
# aimed at the mean bearing; on the truth, and per episode on the camera as built);
# configs/bench/harsh_tracked_enclosing.yaml labels the same starts with the witness's camera
# aimed at the enclosing centre (more of them recoverable).
# Run: homing bench configs/bench/harsh_aim.yaml  (docs/safety.md: the measured table)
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
# robust+mean(+safety): the mean aim named (the mission default is enclosing since issue 21).
controllers: [robust+mean, robust+mean+safety, robust+enclosing, robust+enclosing+safety]
seed: 0
bearing_filter: tracker
tracker_engine: stacked
max_time_s: 60.0
