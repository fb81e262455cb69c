# The paper exactly (Karimian & Tron, eq. (flowadj)): cubic bump, argmin pair, no
# margin, and the damping of its simulations (lambda_0 = 1). The baseline.
landmarks: [A, B, C]
home:
  bearings:
    A: [0.2822, -0.4515, 0.8465]
    B: [0.2229, 0.5016, 0.8359]
    C: [-0.5538, 0.0554, 0.8308]
fov_deg: 90
field:
  eps: auto
  terminal: paper
  range_proxy: min
  guard_margin: 0.0
  tangential_gain: 1.0    # g_t = min(1, sqrt(1 - v.v*)), eq. (flowadj)
control:
  damping: 1.0
  integral_time_s: 0      # the paper's law has no integral action
safety:
  enabled: false          # the paper's law alone: no FOV safety filter (an extension, docs/safety.md)
