# Six landmarks around home at different heights (a mast at F), home 12 m up.
landmarks:
  A: [8, 0, 0]
  B: [4, 7, 0]
  C: [-4, 7, 0]
  D: [-8, 0, -1]
  E: [-4, -7, 0]
  F: [4, -7, -2]
home: [0, 0, -12]
start: [-6, 9, -18]
camera:
  fov_deg: 100
  # `homing sim --camera render` (issue 14): markers of 3.0 m are >= 20 px across at the start
  render: {width: 640, height: 480, marker_size_m: 3.0, exposure_ms: 8, noise_grey: 2.0}
