# The standard bench (configs/bench/standard_safety.yaml: the same worlds, starts, conditions and
# seeds) with a third controller: the robust field with the gimbal aimed at the centre of the
# bearings' smallest enclosing cone (gimbal.aim: enclosing, companion/core/aim.py) and the safety
# filter on (issue 13: the candidate default). 12,600 episodes.
# Run: homing bench configs/bench/standard_aim.yaml  (docs/safety.md)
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
# robust+mean(+safety): the mean aim named (the mission default is enclosing since issue 21).
controllers: [robust+mean, robust+mean+safety, robust+enclosing+safety]
seed: 0
bearing_filter: tracker
# The mission's tracker filter, run by the stacked engine: the same filter as the filterpy
# one the companion flies (equal gate decisions and estimates within 1e-9; identical
# episode metrics, tests/closed_loop/test_tracker_engines.py), faster in lockstep: 6-39 % on
# the shipped worlds (k = 3 to 6), 2.3x at k = 16 (bench/results/speed_2026-12-15b.txt).
tracker_engine: stacked
