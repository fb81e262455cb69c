# Four landmarks at the corners of a 12 m square on the ground, home 10 m above its
# centre: widest desired angle 80.6 deg against a 100 deg camera.
landmarks: {NE: [6, 6, 0], SE: [-6, 6, 0], SW: [-6, -6, 0], NW: [6, -6, 0]}
home: [0, 0, -10]
start: [8, -5, -16]
camera:
  fov_deg: 100
  # `homing sim --camera render` (issue 14): markers of 2.8 m are >= 20 px across at the start
  render: {width: 640, height: 480, marker_size_m: 2.8, exposure_ms: 8, noise_grey: 2.0}
