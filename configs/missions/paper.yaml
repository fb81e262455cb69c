# The paper exactly (Karimian & Tron, eq. (flowadj)): cubic bump, argmin pair, no
# margin, and the damping of its simulations (lambda_0 = 1). The baseline.
landmarks: [A, B, C]
home:
  bearings:
    A: [0.3637, -0.5819, 0.7274]
    B: [0.2850, 0.6412, 0.7125]
    C: [-0.7053, 0.0705, 0.7053]
fov_deg: 90
field:
  eps: auto
  terminal: paper
  range_proxy: min
  guard_margin: 0.0
control:
  damping: 1.0
