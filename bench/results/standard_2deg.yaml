# The standard bench's 2 deg conditions again (configs/bench/standard.yaml, noise 2 deg only),
# measured after the lockstep configured the tracker for the camera's noise
# (EpisodeSpec.match_tracker_noise). Run, as for the README table:
#   homing bench bench/results/standard_2deg.yaml --starts 5 --json bench/results/standard_2deg.json
worlds:
  - ../../configs/worlds/default.yaml
  - ../../configs/worlds/four_10m.yaml
  - ../../configs/worlds/six.yaml
  - ../../configs/worlds/near_coincident.yaml
  - ../../configs/worlds/paper_fig3_2d.yaml
  - ../../configs/worlds/paper_fig3_3d.yaml
  - ../../configs/worlds/paper_fig3_unicycle.yaml
starts: 10
start_seed: 0
min_dist_m: 5.0
max_dist_m: 15.0
margin_deg: 5.0
noise_deg: [2.0]
dropout: [0.0, 0.1]
controllers: [paper, robust, paper+mean, paper+linear, alv, tron]
seed: 0
bearing_filter: tracker
