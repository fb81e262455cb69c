# The robust rows of standard_2deg.yaml again, after the gimbal-acquisition fix
# (companion.core.homing.ACQUIRE_S), same starts and seeds. Run:
#   homing bench bench/results/standard_2deg_robust.yaml --starts 5 --json bench/results/standard_2deg_robust.json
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
controllers: [robust]
seed: 0
bearing_filter: tracker
