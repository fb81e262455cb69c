# The paper's Fig. 3(b) setting: the same planar landmarks and goal [2, 1], a unicycle
# under eq. (unicycle) with k_v = 1, k_w = 2 (mission control.k_v, control.k_w).
landmarks: {A: [0, 0], B: [0, 3], C: [-1, 1.5]}
home: [2, 1]
start: [9, 6]
mission: ../missions/fig3.yaml
camera: {fov_deg: 100, noise_deg: 0.0, dropout: 0.0}
arrival_radius_m: 0.1
# The paper's model is an ideal double integrator (and unicycle): this world keeps the
# autopilot's estimation and actuation errors off, so it stays the paper's setting.
vehicle: {model: unicycle, velocity_bias_m_s: 0, velocity_bias_walk_m_s: 0, accel_scale: 1, accel_offset_m_s2: 0}
