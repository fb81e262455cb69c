# `homing detect` against `homing sim configs/worlds/default.yaml --camera render
# --gcs udpout:127.0.0.1:14560`: the rendering camera's exact intrinsics (640x480, 90 deg
# across the short side: f = 240 px), the world's markers (ids 0, 1, 2 = A, B, C) and the
# mock's gimbal on the second MAVLink endpoint. `homing demo --camera render` writes the
# same file with its own ports.
source: zenoh:homing/camera/image
calibration:
  model: pinhole
  width: 640
  height: 480
  camera_matrix: [[240.0, 0.0, 319.5], [0.0, 240.0, 239.5], [0.0, 0.0, 1.0]]
  dist_coeffs: []
markers:
  dictionary: apriltag_36h11
  size_m: 3.0
  ids: {0: A, 1: B, 2: C}
attitude:
  source: gimbal
  mavlink_url: udpin:127.0.0.1:14560
zenoh:
  connect: [tcp/127.0.0.1:7447]
  listen: [tcp/127.0.0.1:7448]      # `homing fly` connects here for the bearings
