# The harsh bench's starts (configs/bench/harsh.yaml) labelled with the witness's camera aimed
# at the centre of the bearings' smallest enclosing cone (recoverability_aim: enclosing;
# sim/lockstep/recoverability.py): a start recoverable with the mean aim is recoverable with
# this one, and more are (133 of 150 against 94), so this is the harder target for the laws
# that fly gimbal.aim: enclosing. Flown by those laws, without and with the safety filter.
# Run: homing bench configs/bench/harsh_aim_enclosing.yaml  (docs/safety.md)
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
noise_deg: [0.0, 0.5, 2.0]
dropout: [0.0]
controllers: [robust+enclosing, robust+enclosing+safety]
seed: 0
bearing_filter: tracker
tracker_engine: stacked
max_time_s: 60.0
