# Four landmarks at the corners of a 12 m square on the ground, home 10 m above its
# centre: widest desired angle 80.6 deg against a 100 deg camera.
landmarks: {NE: [6, 6, 0], SE: [-6, 6, 0], SW: [-6, -6, 0], NW: [6, -6, 0]}
home: [0, 0, -10]
start: [8, -5, -16]
camera: {fov_deg: 100}
