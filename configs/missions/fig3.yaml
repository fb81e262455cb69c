# The paper's Fig. 3 control setting: mu = f(x) (accel_gain 1) with lambda_0 = 1, on the
# product's robust field. landmarks / home.bearings / fov_deg come from the world.
landmarks: [A, B, C]
home:
  bearings: {A: [-0.8944, -0.4472], B: [-0.7071, 0.7071], C: [-0.9864, 0.1644]}
fov_deg: 100
control:
  accel_gain: 1.0
  damping: 1.0
  integral_time_s: 0      # the paper's law (x'' = -lambda_0 x' + f) has no integral action
arrival:
  max_angle_deg: 1.0
  max_delta: 0.005
