# The paper's Fig. 3(c) setting in 3-D: goal x* = [2, 1, 2] in the paper's z-up frame,
# which is NED [2, 1, -2] (2 m above the ground); 3 landmarks on the ground (ours: the
# paper gives none), widest desired angle 54.7 deg; lambda_0 = 1, mu = f.
landmarks: {A: [0, 0, 0], B: [0, 3, 0], C: [-1, 1.5, 0]}
home: [2, 1, -2]
start: [8, 5, -9]
mission: ../missions/fig3.yaml
camera:
  fov_deg: 90
  # `homing sim --camera render` (issue 14): markers of 1.3 m are >= 20 px across at the start
  render: {width: 640, height: 480, marker_size_m: 1.3, exposure_ms: 8, noise_grey: 2.0}
arrival_radius_m: 0.1
# The paper's model is an ideal double integrator (and unicycle): this world keeps the
# autopilot's estimation and actuation errors off, so it stays the paper's setting.
vehicle: {velocity_bias_m_s: 0, velocity_bias_walk_m_s: 0, accel_scale: 1, accel_offset_m_s2: 0}
