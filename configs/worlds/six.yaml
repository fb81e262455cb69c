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
camera: {fov_deg: 100}
