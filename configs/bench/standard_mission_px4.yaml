# The PX4 flavour of configs/bench/standard_mission.yaml (issue 21 section 1): the same worlds,
# starts, seeds, camera conditions and laws, with PX4's autopilot errors in place of the
# worlds' ArduCopter-like ones (the `px4` error profile, sim/lockstep/error_profiles.py: the
# error model of the lockstep twin configs/worlds/px4_sih.yaml, measured on PX4 SITL's SIH quad:
# velocity estimate biased 0.08 m/s and walking 0.2 m/s over 2 s, drag about 1/s, a 0.3 m/s^2
# sink) and every world flying configs/missions/px4.yaml, which sets `mavlink.autopilot: px4`
# and nothing else, so PX4's defaults are in force (companion/autopilot_defaults.py:
# acceleration setpoints damped on the velocity from the bearings and the commands, the PX4
# gains and their range schedule, field.guard min, arrival.max_angle_deg 0.5; `homing check
# configs/missions/px4.yaml` lists them). The Fig. 3 worlds fly it too (the
# ArduCopter flavour flies their own gain-1 mission there). Run:
#   homing bench configs/bench/standard_mission_px4.yaml
worlds:
  - ../worlds/default.yaml
  - ../worlds/four_10m.yaml
  - ../worlds/six.yaml
  - ../worlds/near_coincident.yaml
  - ../worlds/paper_fig3_2d.yaml
  - ../worlds/paper_fig3_3d.yaml
  - ../worlds/paper_fig3_unicycle.yaml
error_profile: px4
mission: ../missions/px4.yaml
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
