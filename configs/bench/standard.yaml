# The standard bench (issue 6): every shipped world, 100 seeded random starts each
# (5-15 m from home, every landmark 5 deg inside the camera cone), camera noise 0, 0.5
# and 2 deg, dropout 0 and 10 %, the paper's field, the robust defaults, the two
# one-option ablations between them, and two FOV-unaware peers (sim/bench/peers.py). The
# peers skip the unicycle world. Run: homing bench configs/bench/standard.yaml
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
controllers: [paper, robust, paper+mean, paper+linear, alv, tron]
seed: 0
bearing_filter: tracker
# The mission's tracker filter, run by the stacked engine: the same filter as the filterpy
# one the companion flies (equal gate decisions and estimates within 1e-9; identical
# episode metrics, tests/closed_loop/test_tracker_engines.py), faster in lockstep: 6-39 % on
# the shipped worlds (k = 3 to 6), 2.3x at k = 16 (bench/results/speed_2026-12-15b.txt).
tracker_engine: stacked
