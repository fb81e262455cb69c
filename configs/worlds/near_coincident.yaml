# Two landmarks whose home bearings nearly coincide (0.9 deg apart: P2 sits just off the
# ray from home through the top of the mast P1). eq. (chosenpair) must skip only pairs
# whose desired bearings are equal; this pair is distinct but carries almost no range
# information, which stresses range_proxy: min.
landmarks: {P1: [6, -6, -2], P2: [6.75, -6.45, -1], Q: [-5, 4, 0], R: [3, 7, 0]}
home: [0, 0, -12]
start: [-7, -6, -17]
camera:
  fov_deg: 100
  # `homing sim --camera render` (issue 14): markers of 2.6 m are >= 20 px across at the start
  render: {width: 640, height: 480, marker_size_m: 2.6, exposure_ms: 8, noise_grey: 2.0}
