# The paper's Fig. 3(a) setting, planar: 3 landmarks, goal x* = [2, 1], double
# integrator with lambda_0 = 1 and mu = f. The paper gives no landmark positions; these
# are ours: a triangle 2.2-3.0 m from the goal, widest desired angle 71.6 deg.
# Planar worlds run in lockstep only (`homing simulate`).
landmarks: {A: [0, 0], B: [0, 3], C: [-1, 1.5]}
home: [2, 1]
start: [9, 6]
mission: ../missions/fig3.yaml
camera: {fov_deg: 100, noise_deg: 0.3, dropout: 0.02}
arrival_radius_m: 0.1
# The paper's model is an ideal double integrator (and unicycle): this world keeps the
# autopilot's estimation and actuation errors off, so it stays the paper's setting.
vehicle: {drag: 0.0, velocity_bias_m_s: 0, velocity_bias_walk_m_s: 0, accel_scale: 1, accel_offset_m_s2: 0}
